//! The solver that the configuration selects (`[ocp] solver`): IPOPT ([`crate::ipopt`], the
//! paper's and the default) or the SQP on the Riccati QP ([`crate::sqp`]), behind one type, so
//! that the controller, the C ABI, the simulator and the benches choose it by a setting.

use crate::error::Result;
use crate::horizon::{HorizonOcp, OcpSolver};
use crate::ipopt::{Nlp, Point, SolveReport, Solver};
use crate::settings::{OcpSettings, SolverKind};
use crate::sqp::{SqpSolver, Staged};
use std::time::Instant;

/// IPOPT or the SQP (module docs).
pub enum Backend<O: Nlp> {
    /// IPOPT.
    Ipopt(Solver<O>),
    /// The SQP.
    Sqp(Box<SqpSolver<O>>),
}

impl<O: HorizonOcp + Nlp + Staged> OcpSolver<O> for Backend<O> {
    fn build(ocp: O, settings: &OcpSettings) -> Result<Self> {
        Ok(match settings.solver {
            SolverKind::Ipopt => Self::Ipopt(OcpSolver::build(ocp, settings)?),
            SolverKind::Sqp => Self::Sqp(Box::new(OcpSolver::build(ocp, settings)?)),
        })
    }

    fn ocp(&self) -> &O {
        match self {
            Self::Ipopt(s) => OcpSolver::ocp(s),
            Self::Sqp(s) => OcpSolver::ocp(s.as_ref()),
        }
    }

    fn ocp_mut(&mut self) -> &mut O {
        match self {
            Self::Ipopt(s) => OcpSolver::ocp_mut(s),
            Self::Sqp(s) => OcpSolver::ocp_mut(s.as_mut()),
        }
    }

    fn point(&self) -> &Point {
        match self {
            Self::Ipopt(s) => OcpSolver::point(s),
            Self::Sqp(s) => OcpSolver::point(s.as_ref()),
        }
    }

    fn ocp_and_point_mut(&mut self) -> (&O, &mut Point) {
        match self {
            Self::Ipopt(s) => OcpSolver::ocp_and_point_mut(s),
            Self::Sqp(s) => OcpSolver::ocp_and_point_mut(s.as_mut()),
        }
    }

    fn solve(&mut self, warm: bool, deadline: Option<Instant>) -> SolveReport {
        match self {
            Self::Ipopt(s) => OcpSolver::solve(s, warm, deadline),
            Self::Sqp(s) => OcpSolver::solve(s.as_mut(), warm, deadline),
        }
    }

    fn prepares(&self) -> bool {
        match self {
            Self::Ipopt(s) => OcpSolver::prepares(s),
            Self::Sqp(s) => OcpSolver::prepares(s.as_ref()),
        }
    }

    fn prepare(&mut self) {
        match self {
            Self::Ipopt(s) => OcpSolver::prepare(s),
            Self::Sqp(s) => OcpSolver::prepare(s.as_mut()),
        }
    }

    fn solve_prepared(&mut self, deadline: Option<Instant>) -> SolveReport {
        match self {
            Self::Ipopt(s) => OcpSolver::solve_prepared(s, deadline),
            Self::Sqp(s) => OcpSolver::solve_prepared(s.as_mut(), deadline),
        }
    }
}
