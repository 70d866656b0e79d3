//! The planner's control representation: P knots per actuator at given
//! times, read between knots with zero-order hold, linear interpolation or
//! a cubic Hermite spline (MJPC's `zero|linear|cubic` representations).
//!
//! Cubic slopes are finite differences: at an interior knot the mean of the
//! two neighbouring secant slopes, at the ends the one secant. Before the
//! first knot and after the last every representation holds the end value.

use serde::{Deserialize, Serialize};

/// How values between knots are read (`planner.interpolation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    Zero,
    Linear,
    Cubic,
}

/// P knots of `dim` values each; `values[j * dim + i]` is actuator i at `times[j]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    pub times: Vec<f64>,
    pub values: Vec<f64>,
    pub dim: usize,
    pub interpolation: Interpolation,
}

impl Spline {
    /// Knots at `times` (increasing), every knot equal to `value`.
    pub fn constant(times: Vec<f64>, value: &[f64], interpolation: Interpolation) -> Spline {
        let values = times.iter().flat_map(|_| value.iter().copied()).collect();
        Spline { times, values, dim: value.len(), interpolation }
    }

    pub fn knots(&self) -> usize {
        self.times.len()
    }

    /// Knot j's values.
    pub fn knot(&self, j: usize) -> &[f64] {
        &self.values[j * self.dim..(j + 1) * self.dim]
    }

    /// The values at time `t`, written to `out` (`dim` values).
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        let (p, n) = (self.knots(), self.dim);
        assert_eq!(out.len(), n);
        if p == 1 || t <= self.times[0] {
            out.copy_from_slice(self.knot(0));
            return;
        }
        if t >= self.times[p - 1] {
            out.copy_from_slice(self.knot(p - 1));
            return;
        }
        // The segment [t_j, t_{j+1}) holding t.
        let j = self.times.partition_point(|&tj| tj <= t) - 1;
        let (t0, t1) = (self.times[j], self.times[j + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        let (a, b) = (self.knot(j), self.knot(j + 1));
        match self.interpolation {
            Interpolation::Zero => out.copy_from_slice(a),
            Interpolation::Linear => {
                for i in 0..n {
                    out[i] = a[i] + s * (b[i] - a[i]);
                }
            }
            Interpolation::Cubic => {
                // Hermite basis on [0, 1].
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                for i in 0..n {
                    let m0 = self.slope(j, i);
                    let m1 = self.slope(j + 1, i);
                    out[i] = h00 * a[i] + h10 * h * m0 + h01 * b[i] + h11 * h * m1;
                }
            }
        }
    }

    /// Finite-difference slope of coordinate i at knot j.
    fn slope(&self, j: usize, i: usize) -> f64 {
        let p = self.knots();
        let secant = |k: usize| {
            (self.values[(k + 1) * self.dim + i] - self.values[k * self.dim + i]) / (self.times[k + 1] - self.times[k])
        };
        match j {
            0 => secant(0),
            _ if j == p - 1 => secant(p - 2),
            _ => 0.5 * (secant(j - 1) + secant(j)),
        }
    }

    /// The same curve read at new knot `times`: the knots move (MJPC's
    /// shift to the current time), the values are this spline's there.
    pub fn resampled(&self, times: Vec<f64>) -> Spline {
        let mut values = vec![0.0; times.len() * self.dim];
        for (j, &t) in times.iter().enumerate() {
            self.eval(t, &mut values[j * self.dim..(j + 1) * self.dim]);
        }
        Spline { times, values, dim: self.dim, interpolation: self.interpolation }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spline(interp: Interpolation) -> Spline {
        // One coordinate, knots (0, 0), (1, 2), (2, 2), (3, 8).
        Spline { times: vec![0.0, 1.0, 2.0, 3.0], values: vec![0.0, 2.0, 2.0, 8.0], dim: 1, interpolation: interp }
    }

    fn at(s: &Spline, t: f64) -> f64 {
        let mut v = [0.0];
        s.eval(t, &mut v);
        v[0]
    }

    #[test]
    fn zero_order_hold_and_linear() {
        let z = spline(Interpolation::Zero);
        assert_eq!([at(&z, -1.0), at(&z, 0.5), at(&z, 1.0), at(&z, 2.9), at(&z, 9.0)], [0.0, 0.0, 2.0, 2.0, 8.0]);
        let l = spline(Interpolation::Linear);
        assert_eq!([at(&l, 0.25), at(&l, 1.5), at(&l, 2.5), at(&l, 3.5)], [0.5, 2.0, 5.0, 8.0]);
    }

    #[test]
    fn cubic_passes_through_the_knots_with_hand_computed_midpoints() {
        let c = spline(Interpolation::Cubic);
        for (t, v) in [(0.0, 0.0), (1.0, 2.0), (2.0, 2.0), (3.0, 8.0)] {
            assert!((at(&c, t) - v).abs() < 1e-12);
        }
        // Slopes: m0 = 2, m1 = (2 + 0)/2 = 1, m2 = (0 + 6)/2 = 3, m3 = 6.
        // Midpoint of a Hermite segment: (a + b)/2 + h(m_a − m_b)/8.
        assert!((at(&c, 0.5) - (1.0 + (2.0 - 1.0) / 8.0)).abs() < 1e-12);
        assert!((at(&c, 1.5) - (2.0 + (1.0 - 3.0) / 8.0)).abs() < 1e-12);
        assert!((at(&c, 2.5) - (5.0 + (3.0 - 6.0) / 8.0)).abs() < 1e-12);
        // A straight line is reproduced exactly between the knots.
        let line = Spline {
            times: vec![0.0, 0.5, 2.0],
            values: vec![1.0, 2.0, 5.0],
            dim: 1,
            interpolation: Interpolation::Cubic,
        };
        for t in [0.1, 0.7, 1.3, 1.9] {
            assert!((at(&line, t) - (1.0 + 2.0 * t)).abs() < 1e-12);
        }
    }

    #[test]
    fn resampling_shifts_the_knots_and_keeps_the_curve() {
        let l = Spline {
            times: vec![0.0, 1.0, 2.0],
            values: vec![0.0, 10.0, 1.0, 11.0, 3.0, 13.0],
            dim: 2,
            interpolation: Interpolation::Linear,
        };
        let r = l.resampled(vec![0.5, 1.5, 2.5]);
        assert_eq!(r.values, vec![0.5, 10.5, 2.0, 12.0, 3.0, 13.0]);
    }
}
