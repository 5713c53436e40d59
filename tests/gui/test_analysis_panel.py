"""The Analysis tab's damping model: a packing campaign analysed with either model, the one
its views use said beside the selector, as ``effmass analyze --damping`` states it."""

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
