"""Error types for user mistakes: each carries one message that names the field and the fix."""


class JaxgraspError(ValueError):
    """A user-facing error (bad input); the CLI prints its message and exits with code 2."""


class RobotError(JaxgraspError):
    """An unknown robot name, a missing or malformed robot file."""


class SceneError(JaxgraspError):
    """A scene file with a missing, malformed or inconsistent field."""


class PlanFileError(JaxgraspError):
    """A plan file that is not a plan.json of `jaxgrasp plan`, or not a plan of the scene it is used with."""


class JaxgraspWarning(UserWarning):
    """A setting of this machine that may stop a run later, and how to change it; the CLI prints its message."""
