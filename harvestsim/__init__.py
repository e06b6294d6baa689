"""harvestsim: a testbed for scheduling tray-transport robots around human fruit pickers.

Importing ``harvestsim`` registers the ``harvestsim/TrayDispatch-v0`` Gymnasium environment when Gymnasium is
installed. The world model itself (``harvestsim.world``) never imports Gymnasium.
"""

__version__ = "0.1.0"


def _register_env() -> None:
    try:
        import gymnasium  # noqa: F401
    except ImportError:  # the world model works without Gymnasium
        return
    from envs.registration import register_envs

    register_envs()


_register_env()
