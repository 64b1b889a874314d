"""Controller configuration: defaults, validation errors naming the key, registry, tuned PID defaults."""

from __future__ import annotations

import dataclasses
import sys

import pytest

from slopeland.controller import (
    CONTROLLERS,
    IndiConfig,
    IndiController,
    IndiFlowController,
    IndiSoftController,
    PidConfig,
    PidController,
    make_controller,
)
from slopeland.controller.base import Controller
from slopeland.errors import ConfigError


def test_defaults_equal_plant_defaults_and_hover_reset():
    cfg = IndiConfig.from_settings({})
    assert (cfg.m_kg, cfg.Ixx_kgm2, cfg.b_c_m, cfg.g_mps2) == (0.7, 0.01, 0.15, 3.721)
    assert (cfg.u1_min_N, cfg.u1_max_N, cfg.u2_max_Nm, cfg.tau_u1_s, cfg.tau_u2_s) == (
        0.0,
        8.0,
        0.2,
        0.0,
        0.0,
    )
    assert cfg.setpoint_per_s == -0.2
    assert cfg.drift_compensation == "paper" and cfg.effectiveness == "paper" and cfg.attitude_hold is False
    assert cfg.u1_reset_N == pytest.approx(0.7 * 3.721)
    assert IndiConfig.from_settings({"u1_initial_N": 3.0}).u1_reset_N == 3.0


@pytest.mark.parametrize(
    ("settings", "match"),
    [
        ({"k1_per_s": -1}, r"controller\.k1_per_s: must be > 0 \(got -1\)"),
        ({"setpoint_per_s": 0.1}, r"controller\.setpoint_per_s: must be < 0"),
        ({"drift_min_abs_sin_phi": 1.0}, r"controller\.drift_min_abs_sin_phi: must be in \(0, 1\) \(got 1\)"),
        ({"k2_per_s": "2"}, r"controller\.k2_per_s: must be a finite number \(got '2'\)"),
        ({"k2_per_s": True}, r"controller\.k2_per_s: must be a finite number \(got True\)"),
        ({"k2_per_s": float("nan")}, r"controller\.k2_per_s: must be a finite number \(got nan\)"),
        ({"attitude_hold": 1}, r"controller\.attitude_hold: must be true or false"),
        ({"derivative": "magic"}, r"controller\.derivative: must be one of butterworth2, finite_difference"),
        ({"drift_compensation": "on"}, r"controller\.drift_compensation: must be one of paper, off, wls"),
        ({"u1_min_N": 9.0}, r"controller\.u1_min_N: must be < u1_max_N = 8"),
        ({"u1_initial_N": 9.0}, r"controller\.u1_initial_N: must lie within"),
        ({"m_kg": None}, r"controller\.m_kg: must not be None"),
    ],
    ids=lambda v: str(v)[:40],
)
def test_bad_values_name_the_key(settings, match):
    with pytest.raises(ConfigError, match=match):
        IndiConfig.from_settings(settings)


def test_unknown_key_lists_allowed_and_gains_are_per_controller():
    with pytest.raises(ConfigError, match=r"controller: unknown key 'k9' \(allowed: setpoint_per_s, m_kg, "):
        IndiConfig.from_settings({"k9": 1.0})
    with pytest.raises(ConfigError, match=r"unknown key 'kp1_Ns'"):
        make_controller("indi", {"kp1_Ns": 1.0})
    with pytest.raises(ConfigError, match=r"unknown key 'k1_per_s'"):
        make_controller("pid", {"k1_per_s": 1.0})


def test_config_is_frozen_and_validated_on_direct_construction():
    cfg = IndiConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.k1_per_s = 2.0  # type: ignore[misc]
    with pytest.raises(ConfigError, match="k1_per_s"):
        IndiConfig(k1_per_s=0.0)
    assert all(doc for _, _, doc in PidConfig.describe())


def test_registry_and_user_class():
    assert {"indi": IndiController, "pid": PidController, "indi-soft": IndiSoftController,
            "indi-flow": IndiFlowController} == CONTROLLERS  # fmt: skip
    ctrl = make_controller("indi", {"k1_per_s": 1.5, "setpoint_per_s": -0.3})
    assert isinstance(ctrl, Controller) and ctrl.config.k1_per_s == 1.5
    user = make_controller("slopeland.controller.pid:PidController", {"kp1_Ns": 2})
    assert isinstance(user, PidController) and user.config.kp1_Ns == 2.0
    with pytest.raises(ConfigError, match=r"unknown controller 'lqr' \(known: indi, pid"):
        make_controller("lqr", {})
    with pytest.raises(ConfigError, match="cannot import module 'no_such_mod'"):
        make_controller("no_such_mod:X", {})
    with pytest.raises(ConfigError, match="has no class 'Nope'"):
        make_controller("slopeland.controller.pid:Nope", {})
    with pytest.raises(ConfigError, match="does not implement the Controller protocol"):
        make_controller("slopeland.controller.config:IndiConfig", {})


def test_required_signal_names():
    indi = set(IndiController().signal_names)
    required = {"y1", "y2", "y3", "y1_dot", "y2_dot", "nu1", "nu2", "nu3", "du1", "du2", "du1_drift"}
    required |= {"roll_engaged", "drift_engaged"}
    assert required <= indi
    assert {"y1", "y2", "y3", "roll_engaged", "drift_engaged", "du1_p", "du1_i", "du2_p"} <= set(
        PidController().signal_names
    )


def test_pid_defaults_are_the_tuning_result():
    from slopeland.controller.pid_tuning import tune_pid, tuning_report  # (python-control: here, not at collection)

    gains, loops = tune_pid()
    defaults = PidConfig()
    assert gains == {key: getattr(defaults, key) for key in gains}
    for loop in loops:  # the MIGO constraint holds (rounding may move Ms by a little)
        assert max(loop.ms) <= 1.65
        assert min(loop.phase_margin_deg) > 30.0
    report = tuning_report()
    assert report.splitlines()[-1] == "PidConfig keys: " + ", ".join(f"{k} = {v:g}" for k, v in gains.items())
    assert "PM [deg]" in report


def test_a_users_controller_module_is_imported_without_a_bytecode_cache_beside_it(tmp_path, monkeypatch):
    """With Python's default (bytecode written), importing ``mine:Mine`` from the user's folder leaves that folder
    as it was: no ``__pycache__`` (a write outside the run's output folder); the setting is restored after."""
    (tmp_path / "mine.py").write_text("from slopeland.controller.indi import IndiController as Mine\n")
    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    monkeypatch.delitem(sys.modules, "mine", raising=False)
    controller = make_controller("mine:Mine", {}, search_dirs=(str(tmp_path),))
    assert type(controller).__name__ == "IndiController"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.py"] and sys.dont_write_bytecode is False
