"""Model-error robustness table (wind_turbine_env.evaluation.robustness) on hand-made evaluation results."""
import pytest

from wind_turbine_env.evaluation.robustness import markdown_table, model_error_label, model_error_rows


def _result(yaw, overrides=None, termination="", seeds=(0, 1)):
    runs = [{"policy": p, "seed": s, "termination": termination if p == "lifted-rc" else "",
             "supervisor": {"supervisor": "running", "shutdown_reason": ""}, "max_rotor_speed": 2.0,
             "metrics": {"yaw_del": v}} for p, v in yaw.items() for s in seeds]
    return {"baseline": "fast-pid", "scenario": "thesis-acceptance", "seeds": list(seeds), "duration": 200.0,
            "transient": 50.0, "overrides": overrides or {}, "runs": runs,
            "policies": {p: {"yaw_del": v, "pitch_rate_max": 0.1} for p, v in yaw.items()}}


def test_kept_of_nominal_is_the_ratio_of_the_reductions():
    nom = _result({"fast-pid": 200e3, "lifted-rc": 100e3})                    # -50 %
    err = _result({"fast-pid": 250e3, "lifted-rc": 150e3}, {"model_error.stiffness": "0.1"})  # -40 %
    bad = _result({"fast-pid": 200e3, "lifted-rc": 180e3}, {"model_error.mass": "-0.1"}, termination="non-finite")
    rows = {(r["model_error"], r["policy"]): r for r in model_error_rows([nom, err, bad])}
    assert rows["stiffness=0.1", "lifted-rc"]["reduction"] == pytest.approx(0.4)
    assert rows["stiffness=0.1", "lifted-rc"]["kept"] == pytest.approx(0.8)
    assert rows["stiffness=0.1", "lifted-rc"]["yaw_del"] == pytest.approx(150.0)  # kN m
    assert rows["stiffness=0.1", "fast-pid"]["kept"] is None
    assert rows["mass=-0.1", "lifted-rc"]["kept"] == pytest.approx(0.2)
    assert not rows["mass=-0.1", "lifted-rc"]["stable"] and rows["stiffness=0.1", "lifted-rc"]["stable"]
    # a policy that raises the load on the nominal turbine has no reduction to keep
    up = _result({"fast-pid": 200e3, "lifted-rc": 210e3})
    rows_up = model_error_rows([up, _result({"fast-pid": 200e3, "lifted-rc": 205e3}, {"model_error.mass": "0.1"})])
    assert rows_up[-1]["kept"] is None and rows_up[-1]["reduction"] == pytest.approx(-0.025)
    assert "| mass=0.1 | lifted-rc | 205.0 | +2.5 % | - (no nominal reduction) |" in markdown_table(rows_up)
    text = markdown_table(list(rows.values()))
    assert "| stiffness=0.1 | lifted-rc | 150.0 | -40.0 % | 80 % |" in text
    assert "| mass=-0.1 | lifted-rc | 180.0 | -10.0 % | 20 % (below target) |" in text
    assert "ended: non-finite" in text


def test_model_error_label():
    assert model_error_label({"overrides": {}}) == "nominal"
    assert model_error_label({"overrides": {"model_error.mass": "-0.10", "sensors": "ideal"}}) == "mass=-0.1"


def test_inconsistent_results_are_refused():
    nom = _result({"fast-pid": 200e3, "lifted-rc": 100e3})
    with pytest.raises(ValueError, match=r"exactly one result must be without model error; got the model errors "
                                         r"\['nominal', 'nominal'\]"):
        model_error_rows([nom, nom])
    other = _result({"fast-pid": 200e3}, {"model_error.mass": "0.1"}, seeds=(0,))
    with pytest.raises(ValueError, match=r"result 'mass=0.1' has seeds = \[0\], the nominal result \[0, 1\]"):
        model_error_rows([nom, other])
