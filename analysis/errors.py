"""Typed errors of the analysis: each names what is wrong with the input and what to do."""


class AnalysisError(ValueError):
    """Base class for every error the analysis raises on bad input or a failed fit."""


class InvalidSpectrumError(AnalysisError):
    """The frequency grid or the effective-mass values cannot be analysed as given."""


class FitError(AnalysisError):
    """A pole extraction could not produce an answer it can vouch for."""


class DegenerateModelError(FitError):
    """A refinement converged to a model whose parameters the data cannot all determine.

    ``poles`` holds where it converged (rad/s), so that a caller can drop the pole that makes
    the model degenerate and refine again from there rather than from the start.
    """

    def __init__(self, message, poles):
        super().__init__(message)
        self.poles = poles


class InputFormatError(AnalysisError):
    """A text input file does not follow the documented format."""
