//! One evaluation of the navigation field at the applied reference.

use super::circulation::Circulation;
use super::margins::{PairMargin, TargetMargins};
use super::pairs::PairDistances;
use super::settings::FieldSettings;
use crate::error::{check_result, check_vector, ErgError, Result};

/// Gradients shorter than this (m/rad) belong to pairs that q cannot move (two shapes
/// on the base): they get no direction rather than a unit vector of rounding noise.
const GRADIENT_FLOOR: f64 = 1e-12;

/// One evaluation of the field; every vector has `nq` entries.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FieldValue {
    /// ρ = `scale` × (`attraction` + `joint_range` + `repulsion` + `circulation`).
    pub rho: Vec<f64>,
    /// ρ_att = (q_r − q_v) / max(‖q_r − q_v‖, η).
    pub attraction: Vec<f64>,
    /// The joint-range repulsion.
    pub joint_range: Vec<f64>,
    /// The obstacle, human and self-collision repulsion.
    pub repulsion: Vec<f64>,
    /// ρ_circ.
    pub circulation: Vec<f64>,
    /// The part of `repulsion` of the held pairs ([`PairMargin::held`]).
    pub held: Vec<f64>,
    /// σ = max(‖e‖, η) / max(‖e‖∞, η), e = q_r − q_v.
    pub scale: f64,
    /// The number of pairs within their influence margin.
    pub active_pairs: usize,
    /// The smallest signed distance over all pairs (m; `inf` if none).
    pub min_distance: f64,
}

/// The navigation field of one robot: its joint ranges, the settings, the margins frozen
/// at the target, and the workspace of an evaluation.
#[derive(Debug, Clone)]
pub struct NavigationField {
    settings: FieldSettings,
    q_min: Vec<f64>,
    q_max: Vec<f64>,
    margins: TargetMargins,
    circulation: Circulation,
    value: FieldValue,
}

impl NavigationField {
    /// A field over the joint ranges `[q_min, q_max]` (`nq` each), without margins: set
    /// them ([`set_margins`](Self::set_margins)) before evaluating.
    ///
    /// # Returns
    /// An error for settings out of range or joint ranges of different lengths or not
    /// finite.
    pub fn new(settings: FieldSettings, q_min: &[f64], q_max: &[f64]) -> Result<Self> {
        settings.validate()?;
        let n = q_min.len();
        check_vector("q_min", q_min, n)?;
        check_vector("q_max", q_max, n)?;
        let zeros = vec![0.0; n];
        Ok(NavigationField {
            settings,
            q_min: q_min.to_vec(),
            q_max: q_max.to_vec(),
            margins: TargetMargins::default(),
            circulation: Circulation::new(n, n),
            value: FieldValue {
                rho: zeros.clone(),
                attraction: zeros.clone(),
                joint_range: zeros.clone(),
                repulsion: zeros.clone(),
                circulation: zeros.clone(),
                held: zeros,
                scale: 1.0,
                active_pairs: 0,
                min_distance: f64::INFINITY,
            },
        })
    }

    /// The number of joints.
    pub fn nq(&self) -> usize {
        self.q_min.len()
    }

    /// The settings.
    pub fn settings(&self) -> &FieldSettings {
        &self.settings
    }

    /// The margins in use.
    pub fn margins(&self) -> &TargetMargins {
        &self.margins
    }

    /// Replaces the margins frozen at the target (see [`TargetMargins::set`]) and makes
    /// room for an evaluation with that many pairs.
    ///
    /// # Performance
    /// Allocates only when there are more pairs than ever before: call it when the
    /// target is set, not per tick.
    pub fn set_margins(&mut self, target: &[f64], layout: Option<u64>, pairs: &[PairMargin], zeta_low: &[f64], zeta_high: &[f64]) -> Result<()> {
        check_vector("q_r", target, self.nq())?;
        self.margins.set(target, layout, pairs, zeta_low, zeta_high, self.settings.delta_q)?;
        self.circulation.reserve(pairs.len() + self.nq());
        Ok(())
    }

    /// ρ at `q_v` towards `q_r`, from the distances and gradients of `pairs` at `q_v`.
    ///
    /// # Arguments
    /// * `q_v` - the applied reference (rad, `nq`, finite).
    /// * `q_r` - the target (rad, `nq`, finite); the margins should be taken at it
    ///   ([`TargetMargins::is_current`]), which is the caller's to check.
    /// * `pairs` - every pair at `q_v`, in the order of the margins.
    ///
    /// # Returns
    /// The field and its parts, or an error for arguments of the wrong size, pairs that
    /// do not match the margins (set them again), a distance or gradient that is not
    /// finite, or a non-finite result.
    ///
    /// # Performance
    /// One pass over the pairs (a square root and a division per pair within its
    /// class's margin), plus the circulation's QR and Jacobi sweeps over the active
    /// rows; no allocation once the margins are set.
    pub fn evaluate<P: PairDistances + ?Sized>(&mut self, q_v: &[f64], q_r: &[f64], pairs: &P) -> Result<&FieldValue> {
        let n = self.nq();
        check_vector("q_v", q_v, n)?;
        check_vector("q_r", q_r, n)?;
        let count = pairs.count();
        if count != self.margins.pair_count() || self.margins.zeta_low.len() != n {
            return Err(ErgError::Invalid(format!(
                "the field's margins are for {} pairs, the distances have {count}: set the target again",
                self.margins.pair_count()
            )));
        }
        let FieldSettings { eta, delta_q, circulation: gain, margin_growth } = self.settings;
        let NavigationField { q_min, q_max, margins, circulation, value, .. } = self;

        // Attraction and speed scale.
        let (mut e2, mut e_inf) = (0.0, 0.0_f64);
        for ((a, r), v) in value.attraction.iter_mut().zip(q_r).zip(q_v) {
            *a = r - v;
            e2 += *a * *a;
            e_inf = e_inf.max(a.abs());
        }
        let e_norm = e2.sqrt();
        let inv = 1.0 / e_norm.max(eta);
        value.attraction.iter_mut().for_each(|a| *a *= inv);
        value.scale = e_norm.max(eta) / e_inf.max(eta);

        // Joint-range repulsion, target-relative sides.
        let mut near_limit = false;
        for i in 0..n {
            let (low, high) = (q_v[i] - q_min[i], q_max[i] - q_v[i]);
            let (zl, zh) = (margins.zeta_low[i], margins.zeta_high[i]);
            near_limit |= low < zl || high < zh;
            value.joint_range[i] = (zl - low).max(0.0) / (zl - delta_q) - (zh - high).max(0.0) / (zh - delta_q);
        }
        if !near_limit {
            value.joint_range.fill(0.0);
        }

        // Distance repulsion; the active pairs' directions are the circulation's rows.
        value.repulsion.fill(0.0);
        value.held.fill(0.0);
        circulation.clear();
        let reach = margin_growth * (e_norm - eta).max(0.0);
        let (mut active, mut amplitude_max, mut min_distance) = (0, 0.0_f64, f64::INFINITY);
        for (k, m) in margins.pairs.iter().enumerate() {
            let d = pairs.distance(k);
            if !d.is_finite() {
                return Err(ErgError::Invalid(format!("pair {k}: the distance is not finite ({d})")));
            }
            min_distance = min_distance.min(d);
            // The class margin bounds every pair's margin: only those pairs can be active.
            if d >= m.zeta_class {
                continue;
            }
            let g = pairs.gradient(k);
            if g.len() != n {
                return Err(ErgError::Dimension { what: "gradient", expected: n, got: g.len() });
            }
            let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
            // From η on: within it the margins stay the target's.
            let zeta = if margin_growth > 0.0 && m.grows { m.zeta_class.min(m.zeta + reach * norm) } else { m.zeta };
            let amplitude = ((zeta - d) / (zeta - m.delta)).max(0.0);
            if amplitude <= 0.0 {
                continue;
            }
            active += 1;
            amplitude_max = amplitude_max.max(amplitude);
            let unit = if norm <= GRADIENT_FLOOR { 0.0 } else { 1.0 / norm };
            circulation.push_scaled(g, unit);
            let row = circulation.len() - 1;
            let direction = circulation.row(row);
            for (r, x) in value.repulsion.iter_mut().zip(direction) {
                *r += amplitude * x;
            }
            if m.held {
                for (h, x) in value.held.iter_mut().zip(direction) {
                    *h += amplitude * x;
                }
            }
        }
        value.active_pairs = active;
        value.min_distance = min_distance;

        // Circulation: the joints within their margin of a limit are active constraints too.
        if gain > 0.0 && active > 0 {
            for (i, &j) in value.joint_range.iter().enumerate() {
                if j != 0.0 {
                    circulation.push_axis(i);
                }
            }
            circulation.evaluate(&value.attraction, gain * amplitude_max, &mut value.circulation);
        } else {
            value.circulation.fill(0.0);
        }

        let s = value.scale;
        for i in 0..n {
            value.rho[i] = s * (value.attraction[i] + value.joint_range[i] + value.repulsion[i] + value.circulation[i]);
        }
        check_result("the navigation field", &value.rho)?;
        Ok(&self.value)
    }

    /// The last evaluation's value.
    pub fn value(&self) -> &FieldValue {
        &self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pairs given by hand: (distance, gradient).
    struct Fixed(Vec<(f64, Vec<f64>)>);

    impl PairDistances for Fixed {
        fn count(&self) -> usize {
            self.0.len()
        }
        fn distance(&self, k: usize) -> f64 {
            self.0.get(k).map_or(f64::NAN, |p| p.0)
        }
        fn gradient(&self, k: usize) -> &[f64] {
            self.0.get(k).map_or(&[], |p| &p.1)
        }
    }

    const SETTINGS: FieldSettings = FieldSettings { eta: 1e-3, delta_q: 0.05, circulation: 0.5, margin_growth: 1.0 };

    fn margin(zeta: f64, zeta_class: f64, delta: f64, grows: bool, held: bool) -> PairMargin {
        PairMargin { zeta, zeta_class, delta, grows, held }
    }

    fn field(pairs: &[PairMargin], target: &[f64]) -> NavigationField {
        let mut f = NavigationField::new(SETTINGS, &[-3.0, -3.0], &[3.0, 3.0]).unwrap();
        f.set_margins(target, None, pairs, &[0.3, 0.3], &[0.3, 0.3]).unwrap();
        f
    }

    #[test]
    fn parts_follow_their_formulas() {
        // An obstacle pair with a reduced margin that grows, a held person, a self pair
        // without gradient, and a pair beyond its class margin.
        let m = [margin(0.08, 0.15, 0.01, true, false), margin(0.3, 0.3, 0.05, false, true), margin(0.05, 0.05, 0.005, false, false), margin(0.15, 0.15, 0.01, false, false)];
        let target = [1.0, 0.5];
        let mut f = field(&m, &target);
        let q_v = [0.0, 2.8]; // joint 1 within ζ_q = 0.3 of its upper limit
        let pairs = Fixed(vec![(0.1, vec![0.0, 2.0]), (0.1, vec![1.0, 0.0]), (0.03, vec![0.0, 0.0]), (0.2, vec![1.0, 1.0])]);
        let v = f.evaluate(&q_v, &target, &pairs).unwrap().clone();
        let e = [1.0, -2.3];
        let e_norm = (1.0f64 + 2.3 * 2.3).sqrt();
        assert!((v.attraction[0] - e[0] / e_norm).abs() < 1e-15 && (v.attraction[1] - e[1] / e_norm).abs() < 1e-15);
        assert!((v.scale - e_norm / 2.3).abs() < 1e-15);
        assert_eq!(v.joint_range[0], 0.0);
        assert!((v.joint_range[1] + (0.3 - 0.2) / (0.3 - 0.05)).abs() < 1e-15);
        // Pair 0: ζ = min(0.15, 0.08 + 1 · ‖∇d‖ · (‖e‖ − η)) = 0.15.
        let a0 = (0.15 - 0.1) / (0.15 - 0.01);
        let a1 = (0.3 - 0.1) / (0.3 - 0.05);
        let a2 = (0.05 - 0.03) / (0.05 - 0.005);
        assert!((v.repulsion[0] - a1).abs() < 1e-15 && (v.repulsion[1] - a0).abs() < 1e-15);
        assert_eq!(v.held, vec![a1, 0.0]);
        assert_eq!((v.active_pairs, v.min_distance), (3, 0.03));
        // Rows (0, 1), (1, 0), 0 and the joint axis e_1: no tangent space left.
        assert_eq!(v.circulation, vec![0.0, 0.0]);
        for i in 0..2 {
            let sum = v.attraction[i] + v.joint_range[i] + v.repulsion[i];
            assert!((v.rho[i] - v.scale * sum).abs() < 1e-15);
        }
        assert!(a2 > 0.0); // active, but no direction: nothing added
        // Without growth the reduced margin holds: pair 0 is then inactive.
        let mut f = NavigationField::new(FieldSettings { margin_growth: 0.0, ..SETTINGS }, &[-3.0, -3.0], &[3.0, 3.0]).unwrap();
        f.set_margins(&target, None, &m, &[0.3, 0.3], &[0.3, 0.3]).unwrap();
        let v = f.evaluate(&q_v, &target, &pairs).unwrap();
        assert_eq!((v.repulsion[1], v.active_pairs), (0.0, 2));
    }

    #[test]
    fn circulation_slides_along_a_single_constraint() {
        let m = [margin(0.15, 0.15, 0.01, false, false)];
        let target = [1.0, 1.0];
        let mut f = field(&m, &target);
        let pairs = Fixed(vec![(0.08, vec![-0.5, 0.0])]); // obstacle between q_v and q_r on joint 0
        let v = f.evaluate(&[0.0, 0.0], &target, &pairs).unwrap();
        let a = (0.15 - 0.08) / (0.15 - 0.01);
        // t = (0, ρ_att,1), normalized to ‖ρ_att‖ = 1, times gain × amplitude.
        assert_eq!(v.circulation[0], 0.0);
        assert!((v.circulation[1] - 0.5 * a).abs() < 1e-15);
    }

    #[test]
    fn errors_instead_of_panics() {
        let m = [margin(0.15, 0.15, 0.01, false, false)];
        let mut f = field(&m, &[0.0, 0.0]);
        let two = Fixed(vec![(0.1, vec![1.0, 0.0]), (0.1, vec![1.0, 0.0])]);
        assert!(f.evaluate(&[0.0, 0.0], &[0.0, 0.0], &two).is_err()); // other pairs than the margins'
        assert!(f.evaluate(&[0.0, 0.0], &[0.0, 0.0], &Fixed(vec![(f64::NAN, vec![1.0, 0.0])])).is_err());
        assert!(f.evaluate(&[0.0, 0.0], &[0.0, 0.0], &Fixed(vec![(0.1, vec![1.0])])).is_err());
        assert!(f.evaluate(&[0.0], &[0.0, 0.0], &Fixed(vec![(0.1, vec![1.0, 0.0])])).is_err());
        assert!(f.evaluate(&[f64::NAN, 0.0], &[0.0, 0.0], &Fixed(vec![(0.1, vec![1.0, 0.0])])).is_err());
        // Bad margins are refused and leave the old ones.
        let bad = [margin(0.01, 0.15, 0.01, false, false)];
        assert!(f.set_margins(&[0.0, 0.0], None, &bad, &[0.3, 0.3], &[0.3, 0.3]).is_err());
        assert!(f.set_margins(&[0.0, 0.0], None, &m, &[0.3, 0.01], &[0.3, 0.3]).is_err());
        assert_eq!(f.margins().pair_count(), 1);
        assert!(f.margins().is_current(&[0.0, 0.0], None) && !f.margins().is_current(&[0.0, 1e-9], None));
        assert!(!f.margins().is_current(&[0.0, 0.0], Some(3)));
        assert!(NavigationField::new(FieldSettings { eta: 0.0, ..SETTINGS }, &[0.0], &[1.0]).is_err());
        assert!(f.evaluate(&[0.0, 0.0], &[0.0, 0.0], &Fixed(vec![(0.1, vec![1.0, 0.0])])).is_ok());
    }
}
