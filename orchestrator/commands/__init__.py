"""The ``phri-cosim`` verbs, one module each: ``add_parser(subparsers)`` declares the verb's
flags, ``main(args)`` runs it on the parsed arguments and returns the exit code.

``orchestrator.cli`` assembles them; ``flags`` holds the flag groups several verbs share.
The work itself lives in the library (``orchestrator.engine``, ``orchestrator.fmukit``,
``orchestrator.study``), which knows nothing of argparse.
"""
