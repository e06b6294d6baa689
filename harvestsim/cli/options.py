"""Options shared by several sub-commands, declared once so their help and defaults cannot drift apart."""

from __future__ import annotations

WEIGHTS_HELP = ("maskrcnn weights: synthetic (the bundled model), a checkpoint from `harvestsim detector train`, "
                "or coco (torch hub cache only)")


def add_weights_option(parser, required: bool = False) -> None:
    """``--weights`` for the ``maskrcnn`` detector."""
    parser.add_argument("--weights", default=None, required=required, help=WEIGHTS_HELP)
