/*
 * nmpc_decomp.hpp: a header-only RAII wrapper of the C API (nmpc_decomp.h), C++17.
 *
 * Set-up calls (constructor, reset, set_goal, set_obstacles, set_height_band, fk, ik) throw
 * nmpc::Error with the status and the library's message. The cycle call, step(), never throws
 * and never allocates: it returns the status, exactly as nmpc_controller_step does.
 *
 * Ownership: a Controller owns its handle (move-only) and frees it in its destructor.
 * Threads: as the C API; one Controller must not be used by two threads at once.
 */
#ifndef NMPC_DECOMP_HPP
#define NMPC_DECOMP_HPP

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "nmpc_decomp.h"

namespace nmpc {

/* Joint vector, radians. */
using Joints = std::array<double, 6>;
/* Row-major 4x4 homogeneous matrix of the tool frame in {w}, metres. */
using Pose = std::array<double, 16>;

/* A failed set-up call. */
class Error : public std::runtime_error {
 public:
  Error(NmpcStatus status, const std::string &message)
      : std::runtime_error(std::string(nmpc_status_str(status)) + ": " + message), status_(status) {}
  NmpcStatus status() const noexcept { return status_; }

 private:
  NmpcStatus status_;
};

/* A controller handle. */
class Controller {
 public:
  /* From TOML text; nullptr or "" gives the paper's defaults. */
  explicit Controller(const char *config_toml = nullptr) {
    NmpcStatus s = nmpc_controller_new(config_toml, &ctl_);
    if (s != NMPC_OK) throw Error(s, config_message(config_toml));
  }

  /* From a TOML file; relative robot paths resolve against its folder. */
  static Controller from_file(const std::string &path) {
    NmpcController *ctl = nullptr;
    NmpcStatus s = nmpc_controller_new_from_file(path.c_str(), &ctl);
    if (s != NMPC_OK) throw Error(s, "cannot build a controller from " + path);
    return Controller(ctl);
  }

  ~Controller() { nmpc_controller_free(ctl_); }
  Controller(const Controller &) = delete;
  Controller &operator=(const Controller &) = delete;
  Controller(Controller &&other) noexcept : ctl_(std::exchange(other.ctl_, nullptr)) {}
  Controller &operator=(Controller &&other) noexcept {
    if (this != &other) {
      nmpc_controller_free(ctl_);
      ctl_ = std::exchange(other.ctl_, nullptr);
    }
    return *this;
  }

  /* NMPC_NO_PLAN (background mode: the reset took effect, the first plan is still to come and
   * step() holds the arm still) is returned, not thrown. */
  NmpcStatus reset(double t, const Joints &q) {
    const NmpcStatus s = nmpc_controller_reset(ctl_, t, q.data());
    if (s != NMPC_NO_PLAN) check(s);
    return s;
  }

  /* duration <= 0: the shortest within the limits. */
  void set_goal(const Pose &pose, double t_start, double duration = 0.0) {
    check(nmpc_controller_set_goal(ctl_, pose.data(), t_start, duration));
  }

  void set_obstacles(double t, const std::vector<NmpcSphere> &spheres) {
    check(nmpc_controller_set_obstacles(ctl_, t, spheres.data(), spheres.size()));
  }

  void set_height_band(double z_min, double z_max) {
    check(nmpc_controller_set_height_band(ctl_, z_min, z_max));
  }

  /* The cycle: never throws. On NMPC_ERR_INVALID_INPUT for a bad measurement the stream still
   * advanced; read the cycle's command with command(). */
  NmpcStatus step(double t, const Joints &q_measured, Joints &q_command,
                  NmpcStepInfo *info = nullptr) noexcept {
    return nmpc_controller_step(ctl_, t, q_measured.data(), q_command.data(), info);
  }

  /* The last command. */
  Joints command() const {
    Joints q{};
    check(nmpc_controller_command(ctl_, q.data()));
    return q;
  }

  double cycle() const {
    double seconds = 0.0;
    check(nmpc_controller_cycle(ctl_, &seconds));
    return seconds;
  }

  Pose fk(const Joints &q) const {
    Pose pose{};
    check(nmpc_fk(ctl_, q.data(), pose.data()));
    return pose;
  }

  /* Every real IK branch (up to 8), in the library's branch order. */
  std::vector<Joints> ik(const Pose &pose) const {
    std::array<double, 6 * NMPC_IK_MAX_SOLUTIONS> all{};
    std::size_t n = 0;
    check(nmpc_ik(ctl_, pose.data(), all.data(), &n));
    std::vector<Joints> out(n);
    for (std::size_t k = 0; k < n; ++k)
      for (std::size_t j = 0; j < 6; ++j) out[k][j] = all[6 * k + j];
    return out;
  }

  /* The message of the last failed call; valid until the next call. */
  const char *last_error() const noexcept { return nmpc_controller_last_error(ctl_); }

  NmpcController *get() noexcept { return ctl_; }

 private:
  explicit Controller(NmpcController *ctl) noexcept : ctl_(ctl) {}

  static std::string config_message(const char *config_toml) {
    char message[1024] = {0};
    nmpc_config_check(config_toml, message, sizeof message);
    return message;
  }

  void check(NmpcStatus s) const {
    if (s != NMPC_OK) throw Error(s, nmpc_controller_last_error(ctl_));
  }

  NmpcController *ctl_ = nullptr;
};

}  // namespace nmpc

#endif /* NMPC_DECOMP_HPP */
