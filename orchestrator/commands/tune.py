"""``phri-cosim tune SPEC.toml --out DIR``: the tuning study of ``orchestrator.study.tune``."""


def add_parser(subparsers):
    p = subparsers.add_parser("tune", help="search the controller's free parameters for the claims",
                              description="The tuning study (docs/claims.md): an Optuna search "
                                          "over the parameters the thesis leaves open, every "
                                          "trial a resumable batch; DIR/trials.csv, held-out "
                                          "check, figures.")
    p.add_argument("spec", metavar="SPEC", help="tuning spec TOML file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (resumable)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local run hosts, or Dask workers with --dask-local")
    p.add_argument("--dask-local", action="store_true",
                   help="run the trials' batches on a Dask LocalCluster")
    p.set_defaults(handler=main)
    return p


def main(args):
    from ..study.tune import tune

    path = tune(args.spec, args.out, workers=args.workers, dask_local=args.dask_local)
    print(path)
    return 0
