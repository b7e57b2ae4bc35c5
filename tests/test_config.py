"""Tests of erg.Config: defaults, TOML round trip, partial files, validation."""

import math
import pathlib
import re
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from erg.config import Config, GainsConfig, TorqueConfig

PANDA_KP = [400, 300, 300, 250, 50, 45, 15]
PANDA_KD = [10, 40, 10, 30, 3, 3, 1]

ALL_KEYS = {
    "gains": {"kp", "kd"},
    "prediction": {"horizon", "dt", "mode", "distance_stride"},
    "terminal": {"kappa", "energy_max"},
    "torque": {"kappa", "delta"},
    "joint_position": {"kappa", "delta"},
    "joint_speed": {"kappa", "delta"},
    "ee_speed": {"kappa", "v_max", "omega_max", "delta_linear", "delta_angular"},
    "obstacles": {"kappa", "delta", "zeta"},
    "self_collision": {"kappa", "delta", "zeta"},
    "humans": {"kappa", "delta", "zeta", "approach_speed"},
    "navigation": {"eta", "zeta_q", "delta_q", "circulation", "target_relative", "margin_growth"},
    "governor": {"dt_max", "deceleration"},
    "planner": {"enabled", "clearance", "time_budget", "pickup_delay", "step", "stall_window", "stall_motion",
                "stall_distance", "switch_radius"},
}

# every scalar float key with its lower-bound rule: "pos" (> 0) or "nonneg" (>= 0)
FLOAT_KEYS = [
    ("prediction", "horizon", "pos"),
    ("prediction", "dt", "pos"),
    ("terminal", "kappa", "pos"),
    ("torque", "kappa", "pos"),
    ("torque", "delta", "nonneg"),
    ("joint_position", "kappa", "pos"),
    ("joint_position", "delta", "nonneg"),
    ("joint_speed", "kappa", "pos"),
    ("joint_speed", "delta", "nonneg"),
    ("ee_speed", "kappa", "pos"),
    ("ee_speed", "v_max", "pos"),
    ("ee_speed", "omega_max", "pos"),
    ("ee_speed", "delta_linear", "nonneg"),
    ("ee_speed", "delta_angular", "nonneg"),
    ("obstacles", "kappa", "pos"),
    ("obstacles", "delta", "nonneg"),
    ("obstacles", "zeta", "pos"),
    ("self_collision", "kappa", "pos"),
    ("self_collision", "delta", "nonneg"),
    ("self_collision", "zeta", "pos"),
    ("humans", "kappa", "pos"),
    ("humans", "delta", "nonneg"),
    ("humans", "zeta", "pos"),
    ("humans", "approach_speed", "nonneg"),
    ("navigation", "eta", "pos"),
    ("navigation", "zeta_q", "pos"),
    ("navigation", "delta_q", "nonneg"),
    ("navigation", "circulation", "nonneg"),
    ("governor", "dt_max", "pos"),
    ("governor", "deceleration", "pos"),
    ("navigation", "margin_growth", "nonneg"),
]
KAPPAS = [(t, k) for t, k, _ in FLOAT_KEYS if k == "kappa"]
DELTAS = [(t, k) for t, k, r in FLOAT_KEYS if r == "nonneg" and "delta" in k]


def raises_naming(table, key=None):
    """pytest.raises(ValueError) whose message names [table] (and key)."""
    pattern = rf"\[{table}\]"
    if key is not None:
        pattern += rf".*\b{key}\b"
    return pytest.raises(ValueError, match=pattern)


# --------------------------------------------------------------------------
# defaults
# --------------------------------------------------------------------------


def test_defaults_panda():
    c = Config()
    np.testing.assert_array_equal(c.gains.kp, PANDA_KP)
    np.testing.assert_array_equal(c.gains.kd, PANDA_KD)
    assert c.prediction.horizon == 0.5
    assert c.prediction.dt == 1e-3
    assert c.prediction.mode == "fast"
    assert isinstance(c.prediction.distance_stride, int)
    assert c.prediction.distance_stride >= 1
    assert c.horizon_steps == 500
    assert c.ee_speed.v_max == 1.7
    assert c.ee_speed.omega_max == 2.5
    assert c.terminal.energy_max == "auto"
    assert c.joint_position.delta == 0.05
    assert c.torque.delta == 1.0
    assert c.joint_speed.delta == 0.1
    assert (c.obstacles.delta, c.obstacles.zeta) == (0.01, 0.15)
    assert (c.self_collision.delta, c.self_collision.zeta) == (0.005, 0.05)
    assert (c.humans.delta, c.humans.zeta) == (0.05, 0.3)
    assert c.humans.approach_speed == 0.0
    n = c.navigation
    assert (n.eta, n.zeta_q, n.delta_q, n.circulation) == (1e-3, 0.3, 0.05, 0.5)
    assert n.target_relative is True and n.margin_growth == 1.0
    c.check_robot(7)


# Where each field of the Rust fixture's DsmSettings comes from in Config.to_dict():
# (table, key), or (table, kappa key, delta key) for the g(kappa, delta) gains.
RUST_FIXTURE = pathlib.Path(__file__).parents[1] / "rust/erg-core/tests/common/mod.rs"
FIXTURE_KEYS = {
    "kp": ("gains", "kp"),
    "kd": ("gains", "kd"),
    "horizon": ("prediction", "horizon"),
    "dt": ("prediction", "dt"),
    "torque": ("torque", "kappa", "delta"),
    "joint_position": ("joint_position", "kappa", "delta"),
    "joint_speed": ("joint_speed", "kappa", "delta"),
    "ee_linear": ("ee_speed", "kappa", "delta_linear"),
    "ee_angular": ("ee_speed", "kappa", "delta_angular"),
    "v_max": ("ee_speed", "v_max"),
    "omega_max": ("ee_speed", "omega_max"),
    "obstacles": ("obstacles", "kappa", "delta"),
    "humans": ("humans", "kappa", "delta"),
    "human_speed": ("humans", "approach_speed"),
    "self_collision": ("self_collision", "kappa", "delta"),
    "terminal_kappa": ("terminal", "kappa"),
}


def test_rust_benchmark_fixture_uses_config_defaults():
    """The criterion benchmarks and Rust tests predict with Config()'s defaults
    (benchmark_settings in rust/erg-core/tests/common/mod.rs), so their numbers are the
    Python governor's."""
    text = RUST_FIXTURE.read_text()
    body = re.search(r"fn benchmark_settings\(.*?DsmSettings \{\n(.*?)\n    \}", text, re.S).group(1)
    fields = dict(re.findall(r"^\s*(\w+)(?:: (.+?))?,$", body, re.M))
    d = Config().to_dict()
    assert fields.pop("mode") == ""  # the benchmark's parameter: exact or fast
    assert fields.pop("energy_max") == {"auto": "EnergyMax::Auto"}.get(d["terminal"]["energy_max"])
    assert set(fields) == set(FIXTURE_KEYS), "a DsmSettings field without its Config key"
    for name, value in fields.items():
        table, *keys = FIXTURE_KEYS[name]
        if value.startswith("vec!["):
            got = [float(x) for x in value[5:-1].split(",")]
        elif value.startswith("g("):
            got = [float(x) for x in value[2:-1].split(",")]
        else:
            got = [float(value)]
        want = [d[table][k] for k in keys]
        want = want[0] if isinstance(want[0], list) else want
        assert got == want, f"{name} in {RUST_FIXTURE.name}: {got}, Config(): {want}"
    stride = int(re.search(r"const DISTANCE_STRIDE: usize = (\d+);", text).group(1))
    assert stride == d["prediction"]["distance_stride"]


def test_defaults_have_every_table_and_key():
    d = Config().to_dict()
    assert set(d) == set(ALL_KEYS)
    for table, keys in ALL_KEYS.items():
        assert set(d[table]) == keys, table


def test_default_kappas_give_order_one_speed():
    """κ·(comfortable margin) is O(1) rad/s for every class."""
    c = Config()
    comfortable = {
        "torque": 5.0,  # N·m, of the 12 N·m wrist limit
        "joint_position": 0.5,  # rad
        "joint_speed": 1.0,  # rad/s
        "ee_speed": 0.5,  # m/s
        "obstacles": 0.1,  # m
        "self_collision": 0.05,  # m
        "humans": 0.3,  # m
        "terminal": 0.02,  # J, of the ~0.07 J automatic threshold at the Panda's ready pose
    }
    for table, margin in comfortable.items():
        speed = getattr(c, table).kappa * margin
        assert 0.3 <= speed <= 3.0, (table, speed)


def test_gains_are_float64_numpy_and_read_only():
    c = Config.from_dict({"gains": {"kp": [1, 2, 3], "kd": (1, 1, 1)}})
    for arr in (c.gains.kp, c.gains.kd):
        assert isinstance(arr, np.ndarray)
        assert arr.dtype == np.float64
        assert arr.shape == (3,)
    with pytest.raises(ValueError):
        c.gains.kp[0] = -5.0
    assert c.gains.kp[0] == 1.0
    assert Config().gains.kp.dtype == np.float64


def test_gains_are_copied_from_input():
    kp = np.array(PANDA_KP, dtype=float)
    c = Config(gains={"kp": kp, "kd": PANDA_KD})
    kp[0] = 1.0
    assert c.gains.kp[0] == PANDA_KP[0]


def test_integers_become_floats():
    c = Config.from_dict({"torque": {"kappa": 1}})
    assert isinstance(c.torque.kappa, float)
    assert c.torque.kappa == 1.0


def test_numpy_scalars_accepted():
    c = Config.from_dict({"torque": {"kappa": np.float64(0.3)},
                          "prediction": {"distance_stride": np.int64(4)}})
    assert c.torque.kappa == 0.3 and type(c.torque.kappa) is float
    assert c.prediction.distance_stride == 4 and type(c.prediction.distance_stride) is int


# --------------------------------------------------------------------------
# TOML
# --------------------------------------------------------------------------


def test_round_trip_defaults(tmp_path):
    path = tmp_path / "c.toml"
    c = Config()
    c.to_toml(path)
    back = Config.from_toml(path)
    assert back == c
    assert back.to_dict() == c.to_dict()


def test_round_trip_exact_floats(tmp_path):
    c = Config.from_dict(
        {
            "gains": {"kp": [0.1 + 0.2, 1 / 3, 7e-5], "kd": [math.pi, math.e, 1e300]},
            "prediction": {"horizon": 0.3, "dt": 1 / 3000, "mode": "fast", "distance_stride": 7},
            "terminal": {"energy_max": 2.0 / 3.0, "kappa": 1e-9},
            "humans": {"approach_speed": 1.6},
            "navigation": {"circulation": 0.0},
        }
    )
    path = tmp_path / "c.toml"
    c.to_toml(str(path))  # str path too
    back = Config.from_toml(str(path))
    assert back == c
    assert back.gains.kp.tolist() == c.gains.kp.tolist()
    assert back.prediction.dt == 1 / 3000
    assert back.terminal.energy_max == 2.0 / 3.0
    assert back.prediction.mode == "fast"
    # and once more: writing the read-back config gives the same file
    path2 = tmp_path / "c2.toml"
    back.to_toml(path2)
    assert path.read_text() == path2.read_text()


@settings(max_examples=50, deadline=None)
@given(
    horizon=st.floats(1e-3, 10.0),
    frac=st.floats(1e-3, 1.0),
    kappa=st.floats(1e-6, 1e6),
    delta=st.floats(0.0, 1.0),
    kp=st.lists(st.floats(1e-3, 1e4), min_size=1, max_size=9),
    energy=st.one_of(st.just("auto"), st.floats(1e-6, 1e6)),
)
def test_round_trip_property(tmp_path_factory, horizon, frac, kappa, delta, kp, energy):
    dt = horizon * frac
    c = Config.from_dict(
        {
            "gains": {"kp": kp, "kd": [k / 10 for k in kp]},
            "prediction": {"horizon": horizon, "dt": dt},
            "torque": {"kappa": kappa, "delta": delta},
            "terminal": {"energy_max": energy},
        }
    )
    path = tmp_path_factory.mktemp("rt") / "c.toml"
    c.to_toml(path)
    assert Config.from_toml(path) == c


def test_partial_file_one_key(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[torque]\nkappa = 0.5\n")
    c = Config.from_toml(path)
    assert c.torque.kappa == 0.5
    expected = Config().to_dict()
    expected["torque"]["kappa"] = 0.5
    assert c.to_dict() == expected


def test_empty_file_gives_defaults(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text("")
    assert Config.from_toml(path) == Config()


def test_partial_file_empty_table_and_ints(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        "[humans]\n\n[prediction]\nhorizon = 1\nmode = \"fast\"\n"
        "[gains]\nkp = [10, 20]\nkd = [1, 2.5]\n"
    )
    c = Config.from_toml(path)
    assert c.humans == Config().humans
    assert c.prediction.horizon == 1.0 and c.prediction.mode == "fast"
    assert c.prediction.dt == 1e-3
    assert c.horizon_steps == 1000
    np.testing.assert_array_equal(c.gains.kd, [1.0, 2.5])
    c.check_robot(2)


def test_file_with_bad_value_names_key_and_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[torque]\nkappa = -1\n")
    with pytest.raises(ValueError, match=r"\[torque\] kappa must be > 0, got -1") as info:
        Config.from_toml(path)
    assert "bad.toml" in str(info.value)


def test_file_with_unknown_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[torque]\nkapa = 1.0\n")
    with pytest.raises(ValueError, match=r"unknown key 'kapa' in \[torque\]"):
        Config.from_toml(path)


def test_file_with_unknown_table(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[torqe]\nkappa = 1.0\n")
    with pytest.raises(ValueError, match=r"unknown table 'torqe'"):
        Config.from_toml(path)


def test_invalid_toml_syntax(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[torque\nkappa = \n")
    with pytest.raises(ValueError, match="bad.toml"):
        Config.from_toml(path)


def test_toml_nan_and_inf_rejected(tmp_path):
    for text, key in [("[torque]\ndelta = nan\n", "delta"),
                      ("[obstacles]\nzeta = inf\n", "zeta"),
                      ("[gains]\nkp = [1.0, nan]\nkd = [1.0, 1.0]\n", "kp")]:
        path = tmp_path / "bad.toml"
        path.write_text(text)
        table = text.split("]")[0][1:]
        with raises_naming(table, key):
            Config.from_toml(path)


# --------------------------------------------------------------------------
# from_dict / updated / copy
# --------------------------------------------------------------------------


def test_from_dict_none_and_empty():
    assert Config.from_dict({}) == Config()
    assert Config.from_dict(None) == Config()


def test_from_dict_unknown_key_message():
    with pytest.raises(ValueError, match=r"^unknown key 'kapa' in \[torque\]"):
        Config.from_dict({"torque": {"kapa": 1.0}})


def test_unknown_keys_all_named():
    with pytest.raises(ValueError) as info:
        Config.from_dict({"obstacles": {"kapa": 1.0, "zetta": 0.2}})
    msg = str(info.value)
    assert "'kapa'" in msg and "'zetta'" in msg and "[obstacles]" in msg


def test_unknown_table_message():
    with pytest.raises(ValueError, match=r"unknown table 'torqe'"):
        Config.from_dict({"torqe": {"kappa": 1.0}})
    with pytest.raises(ValueError, match=r"unknown table"):
        Config().updated({"foo": {}})


def test_table_not_a_mapping():
    with raises_naming("torque"):
        Config.from_dict({"torque": 3.0})
    with pytest.raises(ValueError):
        Config.from_dict([("torque", {})])


def test_updated_leaves_original_unchanged():
    c = Config()
    before = c.to_dict()
    u = c.updated({"torque": {"kappa": 0.5}, "gains": {"kp": [1.0] * 7}})
    assert u.torque.kappa == 0.5
    assert u.torque.delta == c.torque.delta
    np.testing.assert_array_equal(u.gains.kp, np.ones(7))
    np.testing.assert_array_equal(u.gains.kd, PANDA_KD)
    assert c.to_dict() == before
    assert c == Config()
    assert u.torque is not c.torque and u.gains is not c.gains


def test_updated_builds_on_current_values_not_defaults():
    c = Config().updated({"torque": {"kappa": 0.5}})
    u = c.updated({"torque": {"delta": 2.0}})
    assert (u.torque.kappa, u.torque.delta) == (0.5, 2.0)


def test_updated_bad_value_leaves_original_unchanged():
    c = Config()
    with raises_naming("torque", "kappa"):
        c.updated({"torque": {"kappa": -1}})
    assert c == Config()


def test_updated_none_or_empty_is_a_copy():
    c = Config()
    for u in (c.updated({}), c.updated(None)):
        assert u == c and u is not c


def test_copy_is_independent():
    c = Config()
    d = c.copy()
    assert d == c
    d.torque.kappa = 0.7
    d.gains = {"kp": [1.0] * 7, "kd": [1.0] * 7}
    assert c.torque.kappa == Config().torque.kappa
    np.testing.assert_array_equal(c.gains.kp, PANDA_KP)


def test_to_dict_plain_python():
    d = Config().to_dict()
    assert isinstance(d["gains"]["kp"], list)
    assert all(type(x) is float for x in d["gains"]["kp"])
    d["torque"]["kappa"] = -1.0  # mutating the dict does not touch the config
    assert Config().torque.kappa > 0


def test_construct_with_tables_or_dicts():
    c = Config(torque={"kappa": 0.5}, obstacles=Config().obstacles)
    assert c.torque.kappa == 0.5 and isinstance(c.torque, TorqueConfig)
    assert c.obstacles == Config().obstacles
    with raises_naming("torque"):
        Config(torque=3)
    with raises_naming("torque", "kappa"):
        Config(torque={"kappa": 0})


def test_table_classes_directly():
    t = TorqueConfig(kappa=0.3)
    assert t.delta == 1.0
    with raises_naming("torque", "delta"):
        TorqueConfig(delta=-0.1)
    g = GainsConfig(kp=[1, 2], kd=[3, 4])
    assert g.nq == 2


# --------------------------------------------------------------------------
# validation: each error names its key
# --------------------------------------------------------------------------


@pytest.mark.parametrize("table,key", KAPPAS)
@pytest.mark.parametrize("value", [0, 0.0, -1, -1e-9])
def test_kappa_must_be_positive(table, key, value):
    with pytest.raises(ValueError, match=rf"\[{table}\] kappa must be > 0, got {value}"):
        Config.from_dict({table: {key: value}})


def test_torque_kappa_exact_message():
    with pytest.raises(ValueError) as info:
        Config.from_dict({"torque": {"kappa": -1}})
    assert str(info.value) == "[torque] kappa must be > 0, got -1"


@pytest.mark.parametrize("table,key", DELTAS)
def test_delta_must_be_nonnegative(table, key):
    with pytest.raises(ValueError, match=rf"\[{table}\] {key} must be >= 0"):
        Config.from_dict({table: {key: -0.01}})


@pytest.mark.parametrize("table,key", DELTAS)
def test_delta_zero_allowed(table, key):
    c = Config.from_dict({table: {key: 0.0}})
    assert getattr(getattr(c, table), key) == 0.0


@pytest.mark.parametrize(
    "table,zeta,delta",
    [("obstacles", "zeta", "delta"), ("self_collision", "zeta", "delta"),
     ("humans", "zeta", "delta"), ("navigation", "zeta_q", "delta_q")],
)
def test_zeta_must_exceed_delta(table, zeta, delta):
    with pytest.raises(ValueError, match=rf"\[{table}\] {zeta} must be > {delta}"):
        Config.from_dict({table: {zeta: 0.1, delta: 0.1}})
    with pytest.raises(ValueError, match=rf"\[{table}\] {zeta} must be > {delta}"):
        Config.from_dict({table: {zeta: 0.1, delta: 0.2}})
    # raising delta above the default zeta alone also fails
    default_zeta = getattr(getattr(Config(), table), zeta)
    with pytest.raises(ValueError, match=rf"\[{table}\] {zeta}"):
        Config.from_dict({table: {delta: default_zeta * 2}})
    c = Config.from_dict({table: {zeta: 0.2, delta: 0.1}})
    assert getattr(getattr(c, table), zeta) == 0.2


def test_ee_speed_delta_below_limits():
    with raises_naming("ee_speed", "delta_linear"):
        Config.from_dict({"ee_speed": {"delta_linear": 1.7}})
    with raises_naming("ee_speed", "delta_angular"):
        Config.from_dict({"ee_speed": {"omega_max": 0.1}})


@pytest.mark.parametrize("value", [0, 0.0, -0.5])
def test_horizon_must_be_positive(value):
    with pytest.raises(ValueError, match=r"\[prediction\] horizon must be > 0"):
        Config.from_dict({"prediction": {"horizon": value}})


@pytest.mark.parametrize("value", [0, -1e-3])
def test_dt_must_be_positive(value):
    with pytest.raises(ValueError, match=r"\[prediction\] dt must be > 0"):
        Config.from_dict({"prediction": {"dt": value}})


def test_dt_not_above_horizon():
    with pytest.raises(ValueError, match=r"\[prediction\] dt must be <= horizon"):
        Config.from_dict({"prediction": {"dt": 0.6}})
    with pytest.raises(ValueError, match=r"\[prediction\] dt must be <= horizon"):
        Config.from_dict({"prediction": {"horizon": 1e-4}})
    c = Config.from_dict({"prediction": {"horizon": 0.01, "dt": 0.01}})
    assert c.horizon_steps == 1


@pytest.mark.parametrize("mode", ["Exact", "fasst", "", 1, None, True])
def test_mode_must_be_exact_or_fast(mode):
    with pytest.raises(ValueError, match=r"\[prediction\] mode must be 'exact' or 'fast'"):
        Config.from_dict({"prediction": {"mode": mode}})


@pytest.mark.parametrize("value", [0, -1, 2.0, 2.5, "3", True])
def test_distance_stride_positive_int(value):
    with raises_naming("prediction", "distance_stride"):
        Config.from_dict({"prediction": {"distance_stride": value}})


@pytest.mark.parametrize("value", [0, -1.0, "automatic", "Auto", None, True, [1.0], math.nan, math.inf])
def test_energy_max_number_or_auto(value):
    with raises_naming("terminal", "energy_max"):
        Config.from_dict({"terminal": {"energy_max": value}})


def test_energy_max_accepts_number_and_auto():
    assert Config.from_dict({"terminal": {"energy_max": 3}}).terminal.energy_max == 3.0
    assert Config.from_dict({"terminal": {"energy_max": "auto"}}).terminal.energy_max == "auto"


@pytest.mark.parametrize("table,key,rule", FLOAT_KEYS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_inf_rejected_everywhere(table, key, rule, value):
    with pytest.raises(ValueError, match=rf"\[{table}\] {key} must be finite"):
        Config.from_dict({table: {key: value}})


@pytest.mark.parametrize("table,key,rule", FLOAT_KEYS)
@pytest.mark.parametrize("value", ["1.0", None, True, False, [1.0], {"a": 1}, 1j])
def test_wrong_types_rejected_everywhere(table, key, rule, value):
    with pytest.raises(ValueError, match=rf"\[{table}\] {key} must be a number"):
        Config.from_dict({table: {key: value}})


@pytest.mark.parametrize("table,key,rule", [k for k in FLOAT_KEYS if k[2] == "pos"])
def test_positive_keys_reject_zero(table, key, rule):
    with pytest.raises(ValueError, match=rf"\[{table}\] {key} must be > 0"):
        Config.from_dict({table: {key: 0.0}})


@pytest.mark.parametrize("table,key,rule", [k for k in FLOAT_KEYS if k[2] == "nonneg"])
def test_nonnegative_keys_reject_negative(table, key, rule):
    with pytest.raises(ValueError, match=rf"\[{table}\] {key} must be >= 0"):
        Config.from_dict({table: {key: -1.0}})


@pytest.mark.parametrize("key", ["kp", "kd"])
@pytest.mark.parametrize(
    "value",
    [
        [0.0] * 7,
        [1.0] * 6 + [-1.0],
        [1.0] * 6 + [math.nan],
        [1.0] * 6 + [math.inf],
        [],
        5.0,
        "120",
        None,
        [[1.0] * 7],
        ["a"] * 7,
        [True] * 7,
        [[1.0, 2.0], [3.0]],
        {"a": 1.0},
    ],
)
def test_bad_gain_arrays(key, value):
    with raises_naming("gains", key):
        Config.from_dict({"gains": {key: value}})


def test_gain_lengths_must_match():
    with pytest.raises(ValueError, match=r"\[gains\] kp and kd must have the same length, got 6 and 7"):
        Config.from_dict({"gains": {"kp": [1.0] * 6}})
    c = Config.from_dict({"gains": {"kp": [1.0] * 6, "kd": [1.0] * 6}})
    assert c.gains.nq == 6


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(FLOAT_KEYS),
    st.one_of(
        st.floats(max_value=0.0, exclude_max=True).filter(lambda x: x < 0.0),
        st.just(math.nan),
        st.just(math.inf),
        st.text(max_size=5),
        st.none(),
        st.booleans(),
        st.lists(st.floats(), max_size=3),
    ),
)
def test_bad_scalars_property(entry, value):
    table, key, _ = entry
    with pytest.raises(ValueError, match=rf"\[{table}\] {key}"):
        Config.from_dict({table: {key: value}})


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.one_of(st.floats(max_value=0.0), st.just(math.nan), st.just(-math.inf), st.just(math.inf)),
        min_size=1,
        max_size=3,
    ),
    st.lists(st.floats(1e-3, 1e3), min_size=0, max_size=6),
    st.sampled_from(["kp", "kd"]),
)
def test_bad_gain_entries_property(bad, good, key):
    values = good + bad
    other = "kd" if key == "kp" else "kp"
    with raises_naming("gains", key):
        Config.from_dict({"gains": {key: values, other: [1.0] * len(values)}})


def test_error_leaves_no_partial_state():
    c = Config()
    with pytest.raises(ValueError):
        c.updated({"torque": {"kappa": 0.4}, "obstacles": {"zeta": -1}})
    assert c == Config()


# --------------------------------------------------------------------------
# validated assignment
# --------------------------------------------------------------------------


def test_assignment_is_validated_and_reverts():
    c = Config()
    c.torque.kappa = 0.5
    assert c.torque.kappa == 0.5
    with raises_naming("torque", "kappa"):
        c.torque.kappa = -1.0
    assert c.torque.kappa == 0.5
    with raises_naming("obstacles", "zeta"):
        c.obstacles.delta = 0.5  # above zeta
    assert c.obstacles.delta == 0.01
    with raises_naming("prediction", "dt"):
        c.prediction.dt = 2.0
    assert c.prediction.dt == 1e-3
    with raises_naming("gains", "kp"):
        c.gains.kp = [1.0] * 6  # length differs from kd
    np.testing.assert_array_equal(c.gains.kp, PANDA_KP)
    c.gains = {"kp": [1.0] * 6, "kd": [2.0] * 6}
    assert c.gains.nq == 6


def test_assignment_of_unknown_key_or_table():
    c = Config()
    with pytest.raises(AttributeError, match=r"unknown key 'kapa' in \[torque\]"):
        c.torque.kapa = 1.0
    with pytest.raises(AttributeError, match=r"unknown table 'torqe'"):
        c.torqe = {}


# --------------------------------------------------------------------------
# derived values and robot checks
# --------------------------------------------------------------------------


@pytest.mark.parametrize("horizon,dt,n", [(0.5, 1e-3, 500), (0.3, 1e-3, 300),
                                          (0.1, 0.003, 33), (1.0, 0.3, 3)])
def test_horizon_steps(horizon, dt, n):
    c = Config.from_dict({"prediction": {"horizon": horizon, "dt": dt}})
    assert c.horizon_steps == n
    assert isinstance(c.horizon_steps, int)
    assert c.prediction.horizon_steps == n


def test_check_robot_joint_count():
    c = Config()
    c.check_robot(7)
    c.check_robot(np.int64(7))
    with pytest.raises(ValueError) as info:
        c.check_robot(6)
    assert str(info.value) == "[gains] kp has 7 entries, the robot has 6 joints"
    with raises_naming("gains", "kp"):
        c.check_robot(types.SimpleNamespace(nq=8))
    with pytest.raises(ValueError):
        c.check_robot(0)
    with pytest.raises(ValueError):
        c.check_robot("7")


def panda_like(**overrides):
    values = dict(
        nq=7,
        q_min=np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]),
        q_max=np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
        dq_max=np.array([2.175] * 4 + [2.61] * 3),
        tau_max=np.array([87.0] * 4 + [12.0] * 3),
    )
    values.update(overrides)
    return types.SimpleNamespace(**values)


def test_check_robot_object_margins():
    c = Config()
    c.check_robot(panda_like())
    c.check_robot(types.SimpleNamespace(nq=7))  # limits unknown: only the count
    with raises_naming("torque", "delta"):
        c.updated({"torque": {"delta": 12.0}}).check_robot(panda_like())
    with raises_naming("joint_position", "delta"):
        c.updated({"joint_position": {"delta": 2.0}}).check_robot(panda_like())
    with raises_naming("navigation", "delta_q"):
        c.updated({"navigation": {"delta_q": 2.0, "zeta_q": 2.5}}).check_robot(panda_like())
    with raises_naming("joint_speed", "delta"):
        c.updated({"joint_speed": {"delta": 3.0}}).check_robot(panda_like())


def test_erg_package_exports_config():
    erg = pytest.importorskip("erg")
    if not hasattr(erg, "Config"):
        pytest.skip("erg/__init__.py does not export Config yet")
    assert erg.Config is Config
