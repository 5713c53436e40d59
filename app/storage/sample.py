"""What a run file says about the sample: the material in the cup and its load state."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from effmass.app.errors import CalibrationError, StorageError
from effmass.common.checks import non_negative, positive
from effmass.common.stress_path import LoadBranch

#: How the run file's ``/entry/sample/direction`` spells an unknown branch.
UNKNOWN_BRANCH = ""


def stored_branch(branch: LoadBranch | None) -> str:
    """``branch`` as the run file stores it: ``"load"``, ``"unload"`` or ``""`` (unknown)."""
    return UNKNOWN_BRANCH if branch is None else branch.value


def read_branch(text, where: str) -> LoadBranch | None:
    """The branch stored as ``text`` in ``where`` (see :func:`stored_branch`).

    Raises
    ------
    StorageError
        ``text`` is none of the stored spellings.
    """
    text = str(text)
    if text == UNKNOWN_BRANCH:
        return None
    try:
        return LoadBranch(text)
    except ValueError:
        raise StorageError(f"{where} gives the stress-path branch {text!r}; only 'load', 'unload' "
                           "or '' (unknown) are valid: restore the file from a copy") from None


def _positive(name: str, value, unit: str):
    return None if value is None else positive(value, name, CalibrationError, unit=unit)


@dataclass(frozen=True)
class Sample:
    """The granular sample of a campaign (one cup, one filling).

    Parameters
    ----------
    material : str
        E.g. "tungsten".
    static_mass_kg : float or None
        Weighed mass M0 of the sample in kg (the analysis uses M(0) = M0); None only for
        calibration runs (empty cup). A campaign requires it.
    size_m : float, optional
        Nominal particle size in m (e.g. 150e-6).
    shape : str
        "irregular", "spherical", ...
    coating : str
        E.g. "PDMS 894 cP", or "" for uncoated.
    """

    material: str
    static_mass_kg: float | None
    size_m: float | None = None
    shape: str = ""
    coating: str = ""

    def __post_init__(self):
        if not str(self.material).strip():
            raise CalibrationError("the sample has no material; name it (e.g. 'tungsten')")
        object.__setattr__(self, "static_mass_kg", _positive("static_mass_kg", self.static_mass_kg, "kg"))
        object.__setattr__(self, "size_m", _positive("size_m", self.size_m, "m"))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class LoadState:
    """The stress on the sample during one run.

    Parameters
    ----------
    stress_pa : float, optional
        Uniaxial stress in Pa (from the cap map, or given on import).
    branch : LoadBranch, optional
        Branch of the stress path (None when unknown); stored as ``direction``.
    cap_turns : float, optional
        Cap rotations from first contact.
    """

    stress_pa: float | None = None
    branch: LoadBranch | None = None
    cap_turns: float | None = None

    def __post_init__(self):
        if self.stress_pa is not None:
            object.__setattr__(self, "stress_pa", non_negative(self.stress_pa, "stress_pa", CalibrationError,
                                                               unit="Pa"))
        if self.branch is not None and not isinstance(self.branch, LoadBranch):
            raise CalibrationError(f"branch = {self.branch!r}; use LoadBranch.LOAD, LoadBranch.UNLOAD "
                                   "or None (unknown)")
        if self.cap_turns is not None:
            object.__setattr__(self, "cap_turns", float(self.cap_turns))

    def to_dict(self) -> dict:
        """The run file's sample fields (``direction`` spelled by :func:`stored_branch`)."""
        return {"stress_pa": self.stress_pa, "direction": stored_branch(self.branch),
                "cap_turns": self.cap_turns}
