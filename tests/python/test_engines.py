"""The quarter car in two co-simulation engines written by others, OSP libcosim (libcosimpy)
and ecos (ecospy), each with the bushing FMU and the bodies as a second FMU built here with
pythonfmu (scripts/quarter_car_bodies.py), against the monolithic reference over 1 s.

Both engines use a fixed-step Jacobi algorithm that holds the inputs and sends no
derivatives (the "zoh_late" master of scripts/quarter_car.py): with the FMU's default
input_extrapolation = 1 the coupling is stable at 2e-4 and 1e-4 s; with 0 (hold) it is
not. Bounds ~3x the errors measured 2026-12."""
import pytest

import quarter_car as qc

T = 1.0
MEASURED = {("libcosim", 2e-4): 0.277, ("libcosim", 1e-4): 0.113, ("ecos", 2e-4): 0.275, ("ecos", 1e-4): 0.112}
RUN = {"libcosim": qc.run_libcosim, "ecos": qc.run_ecos}


@pytest.fixture(scope="module")
def bodies_fmu(tmp_path_factory):
    return qc.build_bodies_fmu(str(tmp_path_factory.mktemp("bodies")))


@pytest.fixture(scope="module")
def ref():
    return qc.reference(T)


@pytest.mark.parametrize("engine,H", list(MEASURED), ids=lambda v: str(v))
def test_engine_runs_the_quarter_car_stably_with_the_default_extrapolation(fmu_path, bodies_fmu, ref, engine, H):
    r = RUN[engine](fmu_path, bodies_fmu, H, T)
    err, stable = qc.error_vs_reference(r, ref)
    print(f"\n{engine} H={H:g}: error {err:.3e}, stable {stable}, wall {r['wall']:.2f} s")
    assert len(r["t"]) == round(T / H) + 1
    assert stable
    assert err <= 3 * MEASURED[(engine, H)]


@pytest.mark.parametrize("engine", list(RUN))
def test_engine_with_held_inputs_is_unstable(fmu_path, bodies_fmu, ref, engine):
    r = RUN[engine](fmu_path, bodies_fmu, 2e-4, T, extrapolation=0)
    err, stable = qc.error_vs_reference(r, ref)
    print(f"\n{engine} H=2e-4, input_extrapolation=0: error {err:.3e}, stable {stable}")
    assert not stable and err > 10


def test_libcosim_reads_the_integer_parameters(fmu_path):
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    vr = {v.name: v.valueReference for v in read_model_description(fmu_path).modelVariables}
    ex = CosimExecution.from_step_size(step_size=100000)
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu_path, instance_name="bushing"))
    names = {v.name.decode() if isinstance(v.name, bytes) else v.name for v in ex.slave_variables(i)}
    assert {"memory", "input_extrapolation"} <= names
    ex.integer_initial_value(i, vr["memory"], 2)
    ex.integer_initial_value(i, vr["input_extrapolation"], 0)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.step(3)
    assert obs.last_integer_values(i, [vr["memory"], vr["input_extrapolation"]]) == [2, 0]
