//! MuJoCo MPC's cost norms (`mjpc/norm.cc`): each maps a residual vector to a
//! non-negative number; a cost term is `weight · norm(residual)`.
//!
//! - `quadratic`: ½‖x‖²
//! - `l22`: ((‖x‖²)^(q/2) + p^q)^(1/q) − p; with q = 2 (hammerlab's configs) it
//!   is √(‖x‖² + p²) − p: quadratic near 0, ‖x‖ − p far away.
//! - `l2`: √(‖x‖² + p²) − p (MJPC's L2, the same as `l22` with q = 2)
//! - `smooth_abs`: Σᵢ √(xᵢ² + p²) − p, per coordinate
//! - `cosh`: Σᵢ p²·(cosh(xᵢ/p) − 1)

use serde::{Deserialize, Serialize};

/// The norm of one cost term, as named in a config (`cost.norm`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormKind {
    Quadratic,
    L22,
    L2,
    SmoothAbs,
    Cosh,
}

/// A norm with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Norm {
    Quadratic,
    L22 { p: f64, q: f64 },
    L2 { p: f64 },
    SmoothAbs { p: f64 },
    Cosh { p: f64 },
}

impl Norm {
    /// The norm `kind` with parameter `p` (L22 with q = 2).
    pub fn new(kind: NormKind, p: f64) -> Norm {
        match kind {
            NormKind::Quadratic => Norm::Quadratic,
            NormKind::L22 => Norm::L22 { p, q: 2.0 },
            NormKind::L2 => Norm::L2 { p },
            NormKind::SmoothAbs => Norm::SmoothAbs { p },
            NormKind::Cosh => Norm::Cosh { p },
        }
    }

    /// Whether `p` is a valid parameter for `kind` (the smooth norms need p > 0, cosh divides by it).
    pub fn param_ok(kind: NormKind, p: f64) -> bool {
        match kind {
            NormKind::Quadratic => true,
            NormKind::Cosh => p.is_finite() && p > 0.0,
            _ => p.is_finite() && p >= 0.0,
        }
    }

    /// norm(x).
    pub fn eval(&self, x: &[f64]) -> f64 {
        let sq: f64 = x.iter().map(|v| v * v).sum();
        match *self {
            Norm::Quadratic => 0.5 * sq,
            Norm::L22 { p, q } => (sq.powf(q / 2.0) + p.powf(q)).powf(1.0 / q) - p,
            Norm::L2 { p } => (sq + p * p).sqrt() - p,
            Norm::SmoothAbs { p } => x.iter().map(|v| (v * v + p * p).sqrt() - p).sum(),
            Norm::Cosh { p } => x.iter().map(|v| p * p * ((v / p).cosh() - 1.0)).sum(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }

    // Reference values worked by hand for x = (3, 4), ‖x‖² = 25.
    #[test]
    fn hand_computed_values() {
        let x = [3.0, 4.0];
        close(Norm::Quadratic.eval(&x), 12.5);
        // √(25 + 0.02²) − 0.02 = √25.0004 − 0.02
        close(Norm::L22 { p: 0.02, q: 2.0 }.eval(&x), 25.0004f64.sqrt() - 0.02);
        close(Norm::L2 { p: 0.0 }.eval(&x), 5.0);
        // q = 4: ((25)² + 1⁴)^(1/4) − 1 = 626^(1/4) − 1
        close(Norm::L22 { p: 1.0, q: 4.0 }.eval(&x), 626f64.powf(0.25) - 1.0);
        // (√(9 + 1) − 1) + (√(16 + 1) − 1)
        close(Norm::SmoothAbs { p: 1.0 }.eval(&x), 10f64.sqrt() + 17f64.sqrt() - 2.0);
        // p = 3: 9(cosh 1 − 1) + 9(cosh(4/3) − 1)
        close(Norm::Cosh { p: 3.0 }.eval(&x), 9.0 * (1f64.cosh() - 1.0) + 9.0 * ((4.0f64 / 3.0).cosh() - 1.0));
        // The L22 of the configs (q = 2) equals L2 and is ≈ ‖x‖ far from 0, ≈ ½‖x‖²/p near it.
        close(Norm::new(NormKind::L22, 0.02).eval(&x), Norm::L2 { p: 0.02 }.eval(&x));
        let tiny = [1e-4, 0.0];
        // √(1e-8 + p²) − p = ½·1e-8/p (2.5e-7) up to the next term of the series, ~2e-12.
        assert!((Norm::new(NormKind::L22, 0.02).eval(&tiny) - 0.5 * 1e-8 / 0.02).abs() < 1e-11);
        for n in [Norm::Quadratic, Norm::L22 { p: 0.02, q: 2.0 }, Norm::SmoothAbs { p: 0.1 }, Norm::Cosh { p: 0.5 }] {
            close(n.eval(&[0.0, 0.0, 0.0]), 0.0);
        }
    }
}
