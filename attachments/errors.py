"""The attachment library's one error type.

The library imports nothing from tmpgen, so it has its own exception; it derives from
``ValueError`` (every error here is a bad input value) and its message names the offending
value.  ``tmpgen.belief.belief`` re-raises it as a :class:`tmpgen.errors.ScenarioError` where the value
came from a scenario.
"""

from __future__ import annotations


class AttachmentError(ValueError):
    """An input to the attachment library (pose, covariance, model parameter) is invalid."""
