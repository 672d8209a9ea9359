"""The ``lerobot-roman`` subcommands, one module each: argument parsing -> configuration -> a library call.

Every module exposes ``add_arguments(parser)`` and ``run(args) -> int`` (what :mod:`lerobot_roman.cli` calls), and
the commands that other code spells out (the main job's stages, recorded command lines) one ``argv(**opts)``
builder of their ``lerobot-roman <command> ...`` line (see :func:`._argv.command_argv`). The work itself lives in
the library modules (:mod:`lerobot_roman.training`, :mod:`lerobot_roman.rl`, :mod:`lerobot_roman.viz`, ...).
"""
