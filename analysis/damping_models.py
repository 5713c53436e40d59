"""The damping models the pole fit's uncertainty can assume (README, "What the ``_std`` fields
mean"), with what each is for: the choices of ``--damping`` and of the Analysis tab; and the
statement that the sample hides modes (``--hidden-modes``, the Analysis tab's "hidden modes").
Kept apart from the fit so the command-line parser names them without loading the analysis."""

from __future__ import annotations

#: Model name -> what it assumes and which samples it is for.
DAMPING_MODELS = {
    "free": "no damping model, for samples whose modes scatter about the parabola (the "
            "pole-model presets)",
    "proportional": "damping proportional to stiffness (B = xi K, every mode on one parabola, "
                    "as in granular packings): the std of omega* also spans the modes each "
                    "pole merged and every comparable pole at the main peak",
}


def damping_fit_options(model: str) -> dict:
    """The pole fit's options (``analysis.command.analyze``'s ``fit_options``) of ``model``."""
    if model not in DAMPING_MODELS:
        raise ValueError(f"damping model {model!r}: one of {', '.join(DAMPING_MODELS)}")
    return {"proportional_damping": True} if model == "proportional" else {}


def damping_model_of(fit_options: dict | None) -> str:
    """The damping model whose options (`damping_fit_options`) ``fit_options`` holds."""
    return "proportional" if (fit_options or {}).get("proportional_damping") else "free"


#: What ``--hidden-modes`` (the fit option ``hidden_modes``, ``analysis.resolution_floor``)
#: states and does, and when to use it.
HIDDEN_MODES = ("the sample hides modes closer than the data separate (packings of many grains): "
                "every pole's std gains a resolution floor, which covered omega* on held-out "
                "packings of 1000 grains (0.98-0.99 of the errors within 3 std, against 0.67-0.69 "
                "without); never for a clean sample, whose std it makes 30-540 times the "
                "Cramer-Rao bound")


def uncertainty_fit_options(model: str, hidden_modes: bool) -> dict:
    """The pole fit's options (``analysis.command.analyze``'s ``fit_options``) of the damping
    ``model`` and of the statement, or not, that the sample hides modes closer than the data
    separate: what ``--damping`` and ``--hidden-modes`` (and the Analysis tab's two fields) mean."""
    return {**damping_fit_options(model), **({"hidden_modes": True} if hidden_modes else {})}


def hidden_modes_of(fit_options: dict | None) -> bool:
    """Whether ``fit_options`` (`uncertainty_fit_options`) state that the sample hides modes."""
    return bool((fit_options or {}).get("hidden_modes"))
