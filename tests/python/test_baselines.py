"""The traditional laws the paper compares with: their stated bound (3)/(6), tested in the loop."""

from __future__ import annotations

import numpy as np
import pytest

import iaac

KE = 27_000.0


def final_error(law, duration=3.0, fd=5.0) -> np.ndarray:
    r = iaac.simulate(law, duration=duration, ke=KE, contact="bilateral", desired_force=fd, axis=2)
    return r.ef


def test_stated_bound_of_the_paper_fig8_set():
    law = iaac.AdaptiveVelocity(0.4, 60.0, 0.5, 1e-3)
    np.testing.assert_allclose(law.eta_bound, 1e-3 * 60 / (1e-3 * 60 + 0.4))
    assert law.eta_bound[0] == pytest.approx(0.1304, abs=1e-4)


def test_literal_eta_above_the_bound_diverges_and_the_continuous_reading_converges():
    """docs/design.md §2.5: Fig. 8's η = 0.5 run literally (no T in (5)) is an integral gain of
    η/T."""
    literal = final_error(iaac.AdaptiveVelocity(0.4, 60.0, 0.5, 1e-3, reading="literal"), 1.0)
    assert not np.all(np.isfinite(literal)) or np.max(np.abs(literal[-100:])) > 1e3
    cont = final_error(iaac.AdaptiveVelocity(0.4, 60.0, 0.5, 1e-3, reading="continuous"), 40.0)
    assert np.max(np.abs(cont[-100:])) < 0.05  # slow (the paper: "too slow"), but converging


def test_literal_eta_well_inside_the_bound_converges():
    ef = final_error(iaac.AdaptiveVelocity(0.4, 60.0, 0.02, 1e-3), 3.0)
    assert np.max(np.abs(ef[-100:])) < 1e-3


def test_classical_admittance_keeps_a_steady_state_error_iaac_removes():
    classical = final_error(iaac.ClassicalAdmittance(1.0, 200.0, 1000.0, 1e-3))
    iaac_ = final_error(iaac.IntegralAdmittance(1.0, 200.0, 1000.0, 5.0, 1e-3), 6.0)
    # classical steady force = ke·fd/(k + ke) (N = 0): an error of −fd·k/(k + ke)
    assert classical[-1] == pytest.approx(-5.0 * 1000.0 / (1000.0 + KE), rel=1e-3)
    assert abs(iaac_[-1]) < 1e-3


def test_position_form_needs_k_and_options_are_named():
    with pytest.raises(ValueError, match="k"):
        iaac.AdaptivePosition(1.0, 200.0, 0.0, 0.1, 1e-3)
    with pytest.raises(ValueError, match="reading"):
        iaac.AdaptiveVelocity(0.4, 60.0, 0.5, 1e-3, reading="exact")
    with pytest.raises(ValueError, match="update"):
        iaac.AdaptiveVelocity(0.4, 60.0, 0.5, 1e-3, update="later")
