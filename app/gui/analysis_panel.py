"""The Analysis panel: the campaign's stored runs analysed as ``effmass analyze`` does (with
the damping model ``--damping`` chooses and ``--hidden-modes``), drawn as the paper's figures;
clicking a run shows its fit, poles, parabola and circle."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QHBoxLayout,
    QLabel,
    QListWidget,
    QPushButton,
    QSplitter,
    QTabWidget,
    QVBoxLayout,
    QWidget,
)

from effmass.analysis.damping_models import (
    DAMPING_MODELS,
    HIDDEN_MODES,
    uncertainty_fit_options,
)
from effmass.analysis.errors import AnalysisError
from effmass.app.errors import EffmassError
from effmass.app.gui.analysis_views import FIGURES, by_stress, run_label

#: Views that show the selected run (the others show the whole campaign).
_PER_RUN = ("fit", "poles")


class AnalysisPanel(QWidget):
    """Runs list and the analysis views.

    Parameters
    ----------
    analyse : callable
        ``analyse(fit_options) -> CampaignAnalysis`` of the open campaign, ``fit_options`` as
        ``analysis.command.analyze`` takes them (raises an operator error if there is nothing
        to analyse).

    Attributes
    ----------
    analysis : CampaignAnalysis or None
    runs : list of RunAnalysis
        In the list's order (by stress).
    damping : QComboBox
        The damping model of the stated std (``DAMPING_MODELS``); a change analyses again.
    hidden_modes : QCheckBox
        Whether the sample hides modes closer than the data separate (``--hidden-modes``: a
        resolution floor on every pole's std); a change analyses again.
    views : dict of name -> GraphicsLayoutWidget
    """

    def __init__(self, analyse, parent=None):
        super().__init__(parent)
        self._analyse = analyse
        self.analysis = None
        self.runs = []
        self.views = {}
        self.analyse_button = QPushButton("Analyse the stored runs")
        self.analyse_button.clicked.connect(self.refresh)
        self.damping = QComboBox()
        for name, what in DAMPING_MODELS.items():
            self.damping.addItem(name)
            self.damping.setItemData(self.damping.count() - 1, what, Qt.ItemDataRole.ToolTipRole)
        self.damping.setToolTip("damping model of the stated std: proportional for "
                                "stiffness-proportional damping B = xi K, such as granular "
                                "packings; free for the pole-model presets")
        self.damping.currentTextChanged.connect(self._model_changed)
        self.hidden_modes = QCheckBox("hidden modes")
        self.hidden_modes.setToolTip(f"tick when {HIDDEN_MODES}; analyses again with it")
        self.hidden_modes.toggled.connect(self._model_changed)
        self.message = QLabel("press the button to analyse the campaign's completed runs")
        self.message.setWordWrap(True)
        self.run_list = QListWidget()
        self.run_list.currentRowChanged.connect(self.select)
        self.tabs = QTabWidget()
        splitter = QSplitter()
        splitter.addWidget(self.run_list)
        splitter.addWidget(self.tabs)
        splitter.setSizes([200, 1100])
        top = QHBoxLayout()
        top.addWidget(self.analyse_button)
        top.addWidget(QLabel("damping model"))
        top.addWidget(self.damping)
        top.addWidget(self.hidden_modes)
        top.addWidget(self.message, stretch=1)
        layout = QVBoxLayout(self)
        layout.addLayout(top)
        layout.addWidget(splitter, stretch=1)

    def refresh(self) -> None:
        """Analyse the campaign's completed runs again and redraw every view."""
        try:
            self.analysis = self._analyse(uncertainty_fit_options(self.damping.currentText(),
                                                                  self.hidden_modes.isChecked()))
        except (EffmassError, AnalysisError) as exc:
            self.message.setText(f"cannot analyse: {exc}")
            return
        self.runs = list(by_stress(self.analysis))
        failed = "; ".join(f"{src}: {why}" for src, why in self.analysis.failed)
        self.message.setText(f"{len(self.runs)} runs analysed, std with the "
                             f"{self.analysis.damping_model} damping model" +
                             (" and a resolution floor for hidden modes" if self.analysis.hidden_modes else "") +
                             (f"; failed: {failed}" if failed else ""))
        self.run_list.blockSignals(True)
        self.run_list.clear()
        for run in self.runs:
            f = run.fit.omega_star / 6.283185307179586
            self.run_list.addItem(f"{run_label(run)}  f* {f.real:.0f} Hz")
        self.run_list.blockSignals(False)
        current = self.tabs.currentIndex()
        self.tabs.clear()
        self.views = {}
        for name, make in FIGURES.items():
            self.views[name] = make(self.analysis)
            self.tabs.addTab(self.views[name], name)
        self.tabs.setCurrentIndex(max(current, 0))
        if self.runs:
            self.run_list.setCurrentRow(0)

    def _model_changed(self) -> None:
        if self.analysis is not None:       # the views shown: analyse them with the new model
            self.refresh()

    def select(self, row: int) -> None:
        """Show run ``row``'s fit and poles (a click in the runs list)."""
        if not 0 <= row < len(self.runs):
            return
        for name in _PER_RUN:
            index = list(FIGURES).index(name)
            old = self.views[name]
            self.views[name] = FIGURES[name](self.analysis, self.runs[row])
            self.tabs.removeTab(index)
            self.tabs.insertTab(index, self.views[name], name)
            old.deleteLater()
        self.tabs.setCurrentIndex(list(FIGURES).index("fit"))
