"""``roomseg bench``: the benchmark table of the project versus its references (same run)."""

def add_arguments(p):
    p.add_argument("--quick", action="store_true", help="small sizes, for a smoke test")
    p.add_argument("--only", action="append", help="run only these case modules")


def main(args) -> int:
    from roomseg_jax.benchmarks.table import main as bench_main
    argv = (["--quick"] if args.quick else []) + sum((["--only", o] for o in args.only or []), [])
    return bench_main(argv)
