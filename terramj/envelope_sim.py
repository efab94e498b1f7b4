"""The public path of :mod:`terramj.vehicle.envelope_sim`."""

from terramj.vehicle.envelope_sim import *  # noqa: F403

if __name__ == "__main__":  # python -m terramj.envelope_sim [SOIL] [SPEED]
    raise SystemExit(main())  # noqa: F405
