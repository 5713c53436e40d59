"""A sweep mode's design options from the target uncertainty and time budget an operator gave:
the one builder behind the CLI's ``--mode`` options and the Campaign tab's mode fields, so the
two measure a mode alike. Which mode takes which option is :data:`app.plan.MODE_OPTIONS`."""

from __future__ import annotations

from effmass.app.adaptive_sweep import AdaptiveOptions
from effmass.app.errors import PlanError
from effmass.app.multisine_sweep import MultisineOptions
from effmass.app.plan import MODE_OPTIONS


def mode_options(mode: str, target_uncertainty: float | None = None,
                 time_budget_s: float | None = None) -> AdaptiveOptions | MultisineOptions | None:
    """The design options of ``mode``: ``AdaptiveOptions`` for adaptive, ``MultisineOptions``
    for multisine and combined (the combined mode's multisine part), None for standard.

    Parameters
    ----------
    target_uncertainty : float or None
        Relative std of |omega*| (None: none).
    time_budget_s : float or None
        Sweep time (instrument clock), s (None: none).

    Raises
    ------
    PlanError
        An option ``mode`` does not take (``MODE_OPTIONS``; the callers word it for their
        operator first: the CLI by its flags, the tab disables the field), or a value the
        mode cannot use.
    """
    given = {"target_uncertainty": target_uncertainty, "time_budget_s": time_budget_s}
    refused = [name for name, value in given.items()
               if value is not None and name not in MODE_OPTIONS[mode]]
    if refused:
        raise PlanError(f"{', '.join(refused)}: not taken by the {mode} mode")
    if target_uncertainty is not None and not 0 < target_uncertainty < 1:
        # Checked for every mode here, so 0 is refused alike by the CLI and the tab, not
        # taken as "no target" by the adaptive options.
        raise PlanError(f"target uncertainty {target_uncertainty:g}: a relative std of |omega*| "
                        "between 0 and 1 (e.g. 0.001); leave it out for none")
    if mode == "standard":
        return None
    options = AdaptiveOptions if mode == "adaptive" else MultisineOptions
    return options(target_rel_std=target_uncertainty or 0.0, time_budget_s=time_budget_s)
