//! The workspace (HPIPM's `ocp_qp_ipm_ws`): every buffer of the interior point, sized once from
//! the [`Dims`]. A solve only overwrites values.
//!
//! Per stage the solver works on the stage vector `w_k = [u_k; x_k]` (`nv = nu + nx`), with
//! `RSQ_k = [R Sᵀ; S Q]`, `BA_k = [B A]` and `∇c_k` the constraint rows in the numbering of
//! [`crate::dims`]. Boxes are kept as indices into `w_k`; general rows as `DC_kᵀ = [D C]ᵀ`.

use nalgebra::{DMatrix, DVector};

use crate::Error;
use crate::colsparse::ColSparse;
use crate::dims::Dims;
use crate::settings::Settings;
use crate::status::Info;

/// No soft slack on this constraint.
pub(crate) const HARD: usize = usize::MAX;

/// The buffers of one stage.
#[derive(Clone, Debug)]
pub(crate) struct StageWork {
    pub nu: usize,
    pub nx: usize,
    pub nv: usize,
    pub nx1: usize,
    pub nb: usize,
    pub ng: usize,
    pub ns: usize,
    /// Box rows as indices into `w_k`.
    pub idxb: Vec<usize>,
    /// For each constraint, its soft index, or [`HARD`].
    pub soft_of: Vec<usize>,
    /// For each soft index, its constraint.
    pub idxs: Vec<usize>,

    // Data in the solver's layout, copied at the start of a solve.
    pub rsq: DMatrix<f64>,
    pub g: DVector<f64>,
    pub ba: DMatrix<f64>,
    /// `BA_kᵀ`, for the product `BAᵀ (P BA)` as a column-major `A B`.
    pub bat: DMatrix<f64>,
    pub b_off: DVector<f64>,
    pub dct: DMatrix<f64>,
    /// `BA_k` and `DC_kᵀ` without their zeros, when they are sparse enough
    /// ([`crate::colsparse`]).
    pub ba_sp: ColSparse,
    pub dct_sp: ColSparse,
    pub lb: DVector<f64>,
    pub ub: DVector<f64>,
    /// 1 where the side is finite (an inequality of the QP), 0 where it is not.
    pub mask_l: DVector<f64>,
    pub mask_u: DVector<f64>,
    pub zl: DVector<f64>,
    pub zu: DVector<f64>,
    pub zl2: DVector<f64>,
    pub zu2: DVector<f64>,

    // The iterate.
    pub w: DVector<f64>,
    pub pi: DVector<f64>,
    pub sl: DVector<f64>,
    pub su: DVector<f64>,
    pub lam_l: DVector<f64>,
    pub lam_u: DVector<f64>,
    pub t_l: DVector<f64>,
    pub t_u: DVector<f64>,
    pub lam_sl: DVector<f64>,
    pub lam_su: DVector<f64>,

    // Residuals at the iterate.
    pub cval: DVector<f64>,
    pub res_w: DVector<f64>,
    pub res_b: DVector<f64>,
    pub res_l: DVector<f64>,
    pub res_u: DVector<f64>,
    pub res_sl: DVector<f64>,
    pub res_su: DVector<f64>,

    // The Newton system after the per-stage elimination.
    pub rc_l: DVector<f64>,
    pub rc_u: DVector<f64>,
    pub rc_sl: DVector<f64>,
    pub rc_su: DVector<f64>,
    /// `D = Dl + Du`, the barrier weight of each constraint row.
    pub dd: DVector<f64>,
    /// `1 / t` of each side, for the iteration's right-hand sides and recovery.
    pub inv_t_l: DVector<f64>,
    pub inv_t_u: DVector<f64>,
    /// `ql − qu`, the barrier's gradient term of each constraint row.
    pub qe: DVector<f64>,
    /// `α = r_s + ρ + rc_s / s` and `ζ = Z + d + d_s` of each soft side.
    pub alpha_l: DVector<f64>,
    pub alpha_u: DVector<f64>,
    pub zeta_l: DVector<f64>,
    pub zeta_u: DVector<f64>,

    // The Riccati recursion.
    /// `M_k`, then its partial factor with `P_k` in the trailing block.
    pub m: DMatrix<f64>,
    /// `P_{k+1} BA_k`.
    pub pba: DMatrix<f64>,
    /// `ĝ_k`, then `L11⁻¹ ĝ_u` in its first `nu` entries.
    pub gh: DVector<f64>,
    /// `p_k`.
    pub p: DVector<f64>,
    /// `P_{k+1} r_b + p_{k+1}`.
    pub tmp1: DVector<f64>,

    // The step.
    pub dw: DVector<f64>,
    pub dpi: DVector<f64>,
    pub dsl: DVector<f64>,
    pub dsu: DVector<f64>,
    pub dlam_l: DVector<f64>,
    pub dlam_u: DVector<f64>,
    pub dt_l: DVector<f64>,
    pub dt_u: DVector<f64>,
    pub dlam_sl: DVector<f64>,
    pub dlam_su: DVector<f64>,
    pub dc: DVector<f64>,
}

/// The interior point's memory: sized from the dimensions at construction, overwritten by each
/// solve. One workspace serves one thread at a time; it is `Send`.
#[derive(Clone, Debug)]
pub struct Workspace {
    pub(crate) dims: Dims,
    pub(crate) settings: Settings,
    pub(crate) stages: Vec<StageWork>,
    pub(crate) info: Info,
    /// The number of inequalities of the current QP (finite sides and soft-slack bounds).
    pub(crate) n_ineq: usize,
}

impl Workspace {
    /// Allocates every buffer for QPs of dimensions `dims`.
    ///
    /// # Errors
    /// [`Error::Settings`] when the settings are out of range.
    pub fn new(dims: &Dims, settings: Settings) -> Result<Self, Error> {
        settings.validate()?;
        let stages = (0..=dims.horizon())
            .map(|k| {
                let s = dims.stage(k);
                let (nu, nx, nv) = (s.nu, s.nx, s.nv());
                let nx1 = dims.nx_next(k);
                let (nc, ns, ng) = (s.nc(), s.ns(), s.ng);
                let idxb = s.idxbu.iter().copied().chain(s.idxbx.iter().map(|&i| nu + i)).collect();
                let mut soft_of = vec![HARD; nc];
                for (j, &i) in s.idxs.iter().enumerate() {
                    soft_of[i] = j;
                }
                let v = DVector::zeros;
                StageWork {
                    nu,
                    nx,
                    nv,
                    nx1,
                    nb: s.nbu() + s.nbx(),
                    ng,
                    ns,
                    idxb,
                    soft_of,
                    idxs: s.idxs.clone(),
                    rsq: DMatrix::zeros(nv, nv),
                    g: v(nv),
                    ba: DMatrix::zeros(nx1, nv),
                    bat: DMatrix::zeros(nv, nx1),
                    b_off: v(nx1),
                    dct: DMatrix::zeros(nv, ng),
                    ba_sp: ColSparse::new(nx1, nv),
                    dct_sp: ColSparse::new(nv, ng),
                    lb: v(nc),
                    ub: v(nc),
                    mask_l: v(nc),
                    mask_u: v(nc),
                    zl: v(ns),
                    zu: v(ns),
                    zl2: v(ns),
                    zu2: v(ns),
                    w: v(nv),
                    pi: v(nx1),
                    sl: v(ns),
                    su: v(ns),
                    lam_l: v(nc),
                    lam_u: v(nc),
                    t_l: v(nc),
                    t_u: v(nc),
                    lam_sl: v(ns),
                    lam_su: v(ns),
                    cval: v(nc),
                    res_w: v(nv),
                    res_b: v(nx1),
                    res_l: v(nc),
                    res_u: v(nc),
                    res_sl: v(ns),
                    res_su: v(ns),
                    rc_l: v(nc),
                    rc_u: v(nc),
                    rc_sl: v(ns),
                    rc_su: v(ns),
                    dd: v(nc),
                    inv_t_l: v(nc),
                    inv_t_u: v(nc),
                    qe: v(nc),
                    alpha_l: v(ns),
                    alpha_u: v(ns),
                    zeta_l: v(ns),
                    zeta_u: v(ns),
                    m: DMatrix::zeros(nv, nv),
                    pba: DMatrix::zeros(nx1, nv),
                    gh: v(nv),
                    p: v(nx),
                    tmp1: v(nx1),
                    dw: v(nv),
                    dpi: v(nx1),
                    dsl: v(ns),
                    dsu: v(ns),
                    dlam_l: v(nc),
                    dlam_u: v(nc),
                    dt_l: v(nc),
                    dt_u: v(nc),
                    dlam_sl: v(ns),
                    dlam_su: v(ns),
                    dc: v(nc),
                }
            })
            .collect();
        Ok(Self {
            dims: dims.clone(),
            settings,
            stages,
            info: Info::default(),
            n_ineq: 0,
        })
    }

    /// The dimensions this workspace was sized for.
    pub fn dims(&self) -> &Dims {
        &self.dims
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Replaces the settings (checked; no allocation).
    ///
    /// # Errors
    /// [`Error::Settings`] when they are out of range; the old settings stay.
    pub fn set_settings(&mut self, settings: Settings) -> Result<(), Error> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// What the last solve did.
    pub fn info(&self) -> &Info {
        &self.info
    }
}
