//! `erg._core.NavigationField`: the navigation field's per-tick evaluation, on the
//! distances of a robot in a scene.

use erg_core::geometry::DistanceWorkspace;
use erg_core::navigation::{FieldSettings, NavigationField as CoreField, PairDistances, PairMargin};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::arrays::{read_vector, to_array1, vector};
use crate::error::{invalid, Result};
use crate::robot::Robot;
use crate::scene::Scene;

/// What `evaluate` returns, in the order of `erg.navigation.FieldValue`'s fields: `rho`,
/// `attraction`, `joint_range`, `repulsion`, `circulation`, `scale`, `held`,
/// `active_pairs`, `min_distance`.
pub(crate) type FieldTuple<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    f64,
    Bound<'py, PyArray1<f64>>,
    usize,
    f64,
);

/// The navigation field ρ(q_v, q_r) of one robot: the margins frozen at the target
/// (`set_margins`, computed by `erg.NavigationField.set_target`) and the per-tick
/// evaluation (`evaluate`). One object per field: a call made while another thread's
/// call on the same object runs raises RuntimeError.
#[pyclass(module = "erg._core", name = "NavigationField")]
pub struct NavigationField {
    robot: Py<Robot>,
    field: CoreField,
    /// The caller's q_v and q_r, copied before the core runs.
    q_v: Vec<f64>,
    q_r: Vec<f64>,
}

#[pymethods]
impl NavigationField {
    /// A field for `robot`, with `[navigation]`'s η, δ_q, circulation gain and margin
    /// growth β; no margins yet.
    #[new]
    #[pyo3(signature = (robot, eta, delta_q, circulation, margin_growth))]
    fn new(robot: Bound<'_, Robot>, eta: f64, delta_q: f64, circulation: f64, margin_growth: f64) -> Result<Self> {
        let r = robot.get();
        let n = r.model.nq();
        let q_min: Vec<f64> = r.model.joints.iter().map(|j| j.q_min).collect();
        let q_max: Vec<f64> = r.model.joints.iter().map(|j| j.q_max).collect();
        let field = CoreField::new(FieldSettings { eta, delta_q, circulation, margin_growth }, &q_min, &q_max)?;
        Ok(NavigationField { robot: robot.unbind(), field, q_v: vec![0.0; n], q_r: vec![0.0; n] })
    }

    /// Freezes the margins taken at the target `q_r` in a scene of layout stamp
    /// `layout` (None: no scene): per pair, in the core's pair order, `zeta`,
    /// `zeta_class`, `delta` (m) and the flags `grows`, `held`; per joint `zeta_low`,
    /// `zeta_high` (rad). Not per tick: it allocates when there are more pairs than
    /// before.
    #[pyo3(signature = (q_r, layout, zeta, zeta_class, delta, grows, held, zeta_low, zeta_high))]
    #[allow(clippy::too_many_arguments)]
    fn set_margins(
        &mut self,
        q_r: &Bound<'_, PyAny>,
        layout: Option<u64>,
        zeta: &Bound<'_, PyAny>,
        zeta_class: &Bound<'_, PyAny>,
        delta: &Bound<'_, PyAny>,
        grows: &Bound<'_, PyAny>,
        held: &Bound<'_, PyAny>,
        zeta_low: &Bound<'_, PyAny>,
        zeta_high: &Bound<'_, PyAny>,
    ) -> Result<()> {
        let n = self.field.nq();
        let p = zeta.len().map_err(|_| invalid("zeta must be a 1-D array"))?;
        let per_pair = |obj, name| vector(obj, name, p);
        let (z, zc, d, g, h) =
            (per_pair(zeta, "zeta")?, per_pair(zeta_class, "zeta_class")?, per_pair(delta, "delta")?, per_pair(grows, "grows")?, per_pair(held, "held")?);
        let pairs: Vec<PairMargin> = (0..p)
            .map(|k| PairMargin { zeta: z[k], zeta_class: zc[k], delta: d[k], grows: g[k] != 0.0, held: h[k] != 0.0 })
            .collect();
        let target = vector(q_r, "q_r", n)?;
        let (low, high) = (vector(zeta_low, "zeta_low", n)?, vector(zeta_high, "zeta_high", n)?);
        Ok(self.field.set_margins(&target, layout, &pairs, &low, &high)?)
    }

    /// ρ at `q_v` towards `q_r` in `scene` (copied when the call starts): a tuple in the
    /// order of `erg.navigation.FieldValue`'s fields, or None when the margins were not
    /// taken at this `q_r` and this scene layout, or are for another number of pairs
    /// (set them again, then call again). One distance evaluation of every pair.
    #[pyo3(signature = (q_v, q_r, scene))]
    fn evaluate<'py>(
        &mut self,
        py: Python<'py>,
        q_v: &Bound<'py, PyAny>,
        q_r: &Bound<'py, PyAny>,
        scene: Option<&Scene>,
    ) -> Result<Option<FieldTuple<'py>>> {
        Ok(self.evaluate_then(py, q_v, q_r, scene, |_| Ok(()))?.map(|()| self.value_tuple(py)))
    }
}

impl NavigationField {
    /// The robot the field is for.
    pub(crate) fn robot(&self) -> &Robot {
        self.robot.get()
    }

    /// Evaluates the field at `q_v` towards `q_r` in `scene`, then `then` on the same
    /// distances at `q_v` (every pair's), GIL released. None, without evaluating, when the
    /// margins are not current (see `evaluate`).
    pub(crate) fn evaluate_then<T: Send>(
        &mut self,
        py: Python<'_>,
        q_v: &Bound<'_, PyAny>,
        q_r: &Bound<'_, PyAny>,
        scene: Option<&Scene>,
        then: impl FnOnce(&DistanceWorkspace) -> erg_core::Result<T> + Send,
    ) -> Result<Option<T>> {
        read_vector(q_v, "q_v", &mut self.q_v)?;
        read_vector(q_r, "q_r", &mut self.q_r)?;
        if !self.field.margins().is_current(&self.q_r, scene.map(Scene::layout_stamp)) {
            return Ok(None);
        }
        let NavigationField { robot, field, q_v: qv, q_r: qr } = self;
        robot.get().with_distances(py, q_v, scene, |ws| {
            if ws.count() != field.margins().pair_count() {
                return Ok(None);
            }
            field.evaluate(qv, qr, ws)?;
            then(ws).map(Some)
        })
    }

    /// The last evaluation as the tuple `evaluate` returns.
    pub(crate) fn value_tuple<'py>(&self, py: Python<'py>) -> FieldTuple<'py> {
        let v = self.field.value();
        (
            to_array1(py, &v.rho),
            to_array1(py, &v.attraction),
            to_array1(py, &v.joint_range),
            to_array1(py, &v.repulsion),
            to_array1(py, &v.circulation),
            v.scale,
            to_array1(py, &v.held),
            v.active_pairs,
            v.min_distance,
        )
    }
}
