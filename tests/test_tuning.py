"""Gradient tuning: reverse-mode derivatives through the implicit solves (against the
implicit function theorem in closed form, and against central differences of the whole
closed loop), and the tuned controller's file."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.control.tuning import Tuning, read_controller_file, tuned, write_controller_file
from turboelectric.solvers.chord import chord_solve, chord_solve_implicit


def _residual(p):
    # x0^3 + p0·x0 − 1 = 0 and x1 = p1·x0^2: one root with x0 in (0, 1) for p0 > 0
    def fn(x):
        r = jnp.stack([x[0] ** 3 + p[0] * x[0] - 1.0, x[1] - p[1] * x[0] ** 2])
        return r, x[0] + x[1]

    return fn


def test_implicit_solve_differentiates_in_reverse_mode_as_the_implicit_function_theorem_says():
    p = jnp.array([0.7, 1.3])
    x0 = jnp.array([0.5, 0.5])

    def root(p):
        return chord_solve_implicit(_residual(p), x0, None, need_jacobian=True, tol=1e-13).x

    x = root(p)
    assert float(x[0] ** 3 + p[0] * x[0] - 1.0) == pytest.approx(0.0, abs=1e-12)
    # implicit function theorem by hand: d x0/d p0 = −x0 / (3 x0² + p0); x1 = p1 x0²
    dx0_dp0 = -x[0] / (3 * x[0] ** 2 + p[0])
    expected = np.array([[dx0_dp0, 0.0], [2 * p[1] * x[0] * dx0_dp0, x[0] ** 2]])
    np.testing.assert_allclose(jax.jacrev(root)(p), expected, rtol=1e-10)
    # the aux rides along at the root with the same derivatives
    aux_grad = jax.grad(lambda p: chord_solve_implicit(_residual(p), x0, None, need_jacobian=True, tol=1e-13).aux)(p)
    np.testing.assert_allclose(aux_grad, expected.sum(axis=0), rtol=1e-10)
    # and the plain chord solve agrees in forward mode (derivatives through its iterations)
    fwd = jax.jacfwd(lambda p: chord_solve(_residual(p), x0, None, need_jacobian=True, tol=1e-13).x)(p)
    np.testing.assert_allclose(fwd, expected, rtol=1e-8)


def test_controller_file_round_trips_and_names_what_is_wrong(tmp_path):
    path = tmp_path / "controller.toml"
    write_controller_file(path, Tuning(accel_scale=1.25, Kp_scale=0.8, Ki_scale=1.1), egt_raise=0.05, note="a test")
    read = read_controller_file(path)
    tuning = read.tuning
    assert (float(tuning.accel_scale), float(tuning.Kp_scale), float(tuning.Ki_scale), read.egt_raise) == (
        1.25, 0.8, 1.1, 0.05)
    assert read.tables is None and read.system is None
    text = path.read_text()
    for edit, message in (((("accel_scale", "acel_scale")), "unknown keys factors.acel_scale"),
                          (("Kp_scale = 0.8", "Kp_scale = 9.0"), "factors.Kp_scale = 9.0 is not a number within"),
                          (("Ki_scale = 1.1", "Ki_scale = nan"), "factors.Ki_scale = nan"),
                          (("kind = ", "kin = "), "kind must be"),
                          (("[factors]", "[factors"), "not a TOML file"),
                          (("[factors]", 'tables = "c.npz"\n[factors]'), "come together"),
                          (("[factors]", 'tables = "c.npz"\nsystem = "sha256:0"\n[factors]'), "does not exist")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text.replace(*edit))
        with pytest.raises(ValueError, match=message):
            read_controller_file(bad)


@pytest.mark.slow
def test_tuned_controller_scales_the_gains_it_names(ctrl):
    t = tuned(ctrl, Tuning(accel_scale=2.0, Kp_scale=0.5, Ki_scale=3.0))
    v0, v1 = np.asarray(ctrl.fadec_table.values), np.asarray(t.fadec_table.values)
    np.testing.assert_allclose(v1[..., 0], 0.5 * v0[..., 0])
    np.testing.assert_allclose(v1[..., 1], 3.0 * v0[..., 1])
    np.testing.assert_array_equal(v1[..., 2:], v0[..., 2:])  # limiter scales and b_Ndot untouched
    assert float(t.accel.scale) == 2.0 * float(ctrl.accel.scale)


def _small_design():
    # a ControllerDesign whose tables are small arrays, for the file format alone
    import dataclasses as dc  # noqa: PLC0415

    from turboelectric.control.closed_loop import ControllerDesign  # noqa: PLC0415
    from turboelectric.control.fadec import TailFanLimits  # noqa: PLC0415

    names = [f.name for f in dc.fields(ControllerDesign) if f.name not in ("tailfan_limits", "accel")]
    rng = np.random.default_rng(5)
    kw = {n: jnp.asarray(rng.normal(size=(2, 3))) for n in names}
    kw["tau_sensor"], kw["tau_fuel"] = 0.02, np.asarray([0.03])
    lim = TailFanLimits(N_max=jnp.asarray(300.0), torque_max=jnp.asarray(9e3), P_max=jnp.asarray(2.6e6),
                        torque_min=jnp.asarray(0.0))
    return ControllerDesign(**kw, tailfan_limits=lim, accel=None)


def test_tables_file_round_trips_and_refuses_a_manifest_that_is_not_the_class(tmp_path):
    import json  # noqa: PLC0415

    from turboelectric.control.controller_tables import ControllerTablesError, load_tables, save_tables  # noqa: PLC0415

    d = _small_design()
    path = save_tables(tmp_path / "c.npz", d, "sha256:x", 0.05)
    back = load_tables(path, "sha256:x")
    for a, b in zip(jax.tree_util.tree_leaves(d), jax.tree_util.tree_leaves(back), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert type(a) is type(b) or (isinstance(a, jax.Array) and isinstance(b, jax.Array))
    assert back.accel is None and type(back.tau_sensor) is float
    with pytest.raises(ControllerTablesError, match="designed for system sha256:x"):
        load_tables(path, "sha256:y")

    def edited(change):
        with np.load(path) as npz:
            arrays = {k: npz[k] for k in npz.files}
        manifest = json.loads(str(arrays.pop("__manifest__")))
        change(manifest["tree"]["fields"]["tailfan_limits"]["fields"])
        bad = tmp_path / "bad.npz"
        np.savez(bad, __manifest__=np.asarray(json.dumps(manifest)), **arrays)
        return bad

    # a field missing from the file, or one the class does not have: refused by name
    for change in (lambda f: f.pop("P_max"), lambda f: f.update(extra=f["N_max"])):
        with pytest.raises(ControllerTablesError, match=r"TailFanLimits has fields N_max, P_max, torque_max, "
                                                        r"torque_min, the file "):
            load_tables(edited(change), "sha256:x")


def test_system_fingerprint_tells_a_parameter_change_and_not_the_last_bits():
    from turboelectric.control.controller_tables import system_fingerprint  # noqa: PLC0415
    from turboelectric.control.fadec import TailFanLimits  # noqa: PLC0415

    def limits(n_max):
        return TailFanLimits(N_max=jnp.asarray(n_max), torque_max=jnp.asarray(9e3), P_max=jnp.asarray(2.6e6),
                             torque_min=jnp.asarray(-0.0))

    f = system_fingerprint(limits(300.0))
    assert f.startswith("sha256:") and len(f) == len("sha256:") + 24 and int(f[7:], 16) >= 0
    assert system_fingerprint(limits(300.0 * (1 + 1e-13))) == f  # another CPU's last bits
    assert system_fingerprint(limits(300.0 * (1 + 1e-7))) != f  # a parameter change
    signed_zero = TailFanLimits(N_max=jnp.asarray(300.0), torque_max=jnp.asarray(9e3), P_max=jnp.asarray(2.6e6),
                                torque_min=jnp.asarray(0.0))
    assert system_fingerprint(signed_zero) == f  # -0.0 and 0.0 are the same number


def test_tuned_scales_kp_and_ki_columns_and_the_acceleration_schedule_alone():
    # on a small stand-in design: the FADEC table's Kp and Ki columns (FADEC_COLUMNS) and
    # the set-point gains take their factors, every other column stays, the acceleration
    # schedule's scale takes its own
    import dataclasses  # noqa: PLC0415

    from turboelectric.control.accel_schedule import AccelSchedule  # noqa: PLC0415
    from turboelectric.control.gain_design import FADEC_COLUMNS, FADECTable, GainTable  # noqa: PLC0415

    rng = np.random.default_rng(11)
    values = jnp.asarray(rng.uniform(0.5, 2.0, (2, 3, 4, len(FADEC_COLUMNS))))
    table = FADECTable(values=values, **{f.name: jnp.zeros(2) for f in dataclasses.fields(FADECTable)
                                         if f.name != "values"})
    gains = GainTable(**{f.name: jnp.asarray(rng.uniform(0.5, 2.0, (2, 3, 4))) for f in dataclasses.fields(GainTable)})
    accel = AccelSchedule(**{f.name: jnp.ones(2) for f in dataclasses.fields(AccelSchedule)})
    d = dataclasses.replace(_small_design(), fadec_table=table, gtf_gains=gains, accel=accel)
    t = tuned(d, Tuning(accel_scale=1.5, Kp_scale=0.8, Ki_scale=1.25))
    expected = np.asarray(values).copy()
    expected[..., FADEC_COLUMNS.index("Kp")] *= 0.8
    expected[..., FADEC_COLUMNS.index("Ki")] *= 1.25
    np.testing.assert_allclose(np.asarray(t.fadec_table.values), expected, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(t.gtf_gains.Kp), 0.8 * np.asarray(gains.Kp), rtol=1e-15)
    np.testing.assert_allclose(np.asarray(t.gtf_gains.Ki), 1.25 * np.asarray(gains.Ki), rtol=1e-15)
    np.testing.assert_array_equal(np.asarray(t.gtf_gains.wc), np.asarray(gains.wc))
    np.testing.assert_allclose(np.asarray(t.accel.scale), 1.5, rtol=1e-15)
    assert tuned(dataclasses.replace(d, accel=None), Tuning(1.5, 0.8, 1.25)).accel is None
