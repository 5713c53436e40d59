"""The Analysis tab's damping model and "hidden modes": a packing campaign analysed with
either model, with and without the resolution floor, what its views use said beside the
selector, as ``effmass analyze --damping`` and ``--hidden-modes`` state it."""

from __future__ import annotations

import pytest
from PySide6.QtCore import Qt

from effmass.analysis.damping_models import DAMPING_MODELS
from effmass.app.campaign import Campaign
from effmass.app.gui.analysis_panel import AnalysisPanel
from effmass.app.gui.analysis_views import by_stress, plus_minus

_TWO_PI = 6.283185307179586


def _note(panel) -> str:
    return panel.views["fit"].ci.getItem(0, 0).text


def test_the_damping_model_chosen_states_the_std_the_views_show(qtbot, packing_demo_campaign):
    # N = 100: comparable modes at the main peak, where the two models state different stds
    # (tests/e2e/test_damping_cli.py).
    campaign = Campaign.open(packing_demo_campaign)
    panel = AnalysisPanel(campaign.analysis)
    qtbot.addWidget(panel)
    assert [panel.damping.itemText(i) for i in range(panel.damping.count())] == list(DAMPING_MODELS)
    assert panel.damping.currentText() == "free"
    assert "granular packings" in panel.damping.toolTip()
    panel.damping.setCurrentText("proportional")      # nothing analysed yet: nothing re-run
    assert panel.analysis is None
    panel.damping.setCurrentText("free")
    qtbot.mouseClick(panel.analyse_button, Qt.MouseButton.LeftButton)
    free = panel.analysis
    assert panel.message.text() == "2 runs analysed, std with the free damping model"
    free_note = _note(panel)
    assert free_note.endswith("(damping: free)")      # as the status line, and in 'effmass figures'

    panel.damping.setCurrentText("proportional")      # analysed again with the model chosen
    proportional = panel.analysis
    assert proportional is not free and proportional.damping_model == "proportional"
    assert panel.message.text() == "2 runs analysed, std with the proportional damping model"
    expected = Campaign.open(packing_demo_campaign).analysis({"proportional_damping": True})
    for shown, cli, before in zip(by_stress(proportional), by_stress(expected), by_stress(free)):
        assert shown.fit.omega_star_std == cli.fit.omega_star_std
        assert shown.fit.omega_star == before.fit.omega_star     # same poles, other std
        assert abs(shown.fit.omega_star_std.real) != pytest.approx(
            abs(before.fit.omega_star_std.real), rel=0.05)
    first = by_stress(proportional)[0].fit
    star, std = first.omega_star / _TWO_PI, first.omega_star_std / _TWO_PI
    assert f"Re f* = {plus_minus(star.real, std.real)} Hz" in _note(panel)
    assert _note(panel) != free_note and _note(panel).endswith("(damping: proportional)")


def test_hidden_modes_widen_the_std_the_views_show_and_say_so(qtbot, packing_demo_campaign):
    campaign = Campaign.open(packing_demo_campaign)
    panel = AnalysisPanel(campaign.analysis)
    qtbot.addWidget(panel)
    assert panel.hidden_modes.text() == "hidden modes" and not panel.hidden_modes.isChecked()
    assert "closer than the data separate" in panel.hidden_modes.toolTip()
    assert "never for a clean sample" in panel.hidden_modes.toolTip()
    panel.hidden_modes.setChecked(True)               # nothing analysed yet: nothing re-run
    assert panel.analysis is None
    panel.hidden_modes.setChecked(False)
    panel.damping.setCurrentText("proportional")
    qtbot.mouseClick(panel.analyse_button, Qt.MouseButton.LeftButton)
    plain = panel.analysis
    assert not plain.hidden_modes
    plain_note = _note(panel)

    panel.hidden_modes.setChecked(True)               # analysed again, the damping model kept
    hidden = panel.analysis
    assert hidden is not plain and hidden.hidden_modes and hidden.damping_model == "proportional"
    assert panel.message.text() == ("2 runs analysed, std with the proportional damping model and a "
                                    "resolution floor for hidden modes")
    expected = Campaign.open(packing_demo_campaign).analysis({"proportional_damping": True, "hidden_modes": True})
    for shown, cli, before in zip(by_stress(hidden), by_stress(expected), by_stress(plain)):
        assert shown.fit.omega_star_std == cli.fit.omega_star_std
        assert shown.fit.omega_star == before.fit.omega_star     # same poles, wider std
        assert shown.fit.omega_star_std.real > before.fit.omega_star_std.real
        assert shown.fit.omega_star_std.imag > before.fit.omega_star_std.imag
    first = by_stress(hidden)[0].fit
    star, std = first.omega_star / _TWO_PI, first.omega_star_std / _TWO_PI
    assert f"Re f* = {plus_minus(star.real, std.real)} Hz" in _note(panel)
    assert _note(panel).endswith("(damping: proportional, hidden modes)")
    assert plain_note.endswith("(damping: proportional)")

    panel.hidden_modes.setChecked(False)              # and back
    assert not panel.analysis.hidden_modes
    assert panel.message.text() == "2 runs analysed, std with the proportional damping model"
    assert [r.fit.omega_star_std for r in by_stress(panel.analysis)] == \
        [r.fit.omega_star_std for r in by_stress(plain)]
