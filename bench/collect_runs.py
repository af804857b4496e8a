"""Collects the runs of bench/train-seeds.sh and the ensembles of bench/ensemble.sh into one
JSON file of figures, and prints one line a recipe or ensemble.

A recipe is NAME=PREFIX:SEEDS, its runs WORK_DIR/PREFIX-SEED (seeds comma-separated); a run
counts once both its evaluations (PREFIX-SEED.d.json, .s.json) are written, and a recipe
with a seed missing is reported with the seeds it has, and says so. An ensemble is the
OUT_PREFIX bench/ensemble.sh wrote, relative to WORK_DIR.

Usage: collect_runs.py WORK_DIR OUT.json CPU [--recipe NAME=PREFIX:SEEDS]... [--ensemble NAME]...
  e.g. collect_runs.py /work/w fig.json "AMD EPYC Zen 5" --recipe best=bnk:7,8,9 --ensemble ens-best789
"""
import argparse
import json
import os
import statistics as st
import sys

KEYS = ('scorer', 'auc', 'auc_ci', 'fpr95', 'accuracy', 'per_kind')


def evaluation(base):
    """The D and S evaluations written for BASE, the figures this file keeps."""
    out = {}
    for split in ('d', 's'):
        with open(f'{base}.{split}.json') as f:
            report = json.load(f)
        out[split] = {k: report[k] for k in KEYS}
    return out


def run(work, prefix, seed):
    """One run's figures, or None while its evaluations are not both written."""
    base = f'{work}/{prefix}-{seed}'
    if not all(os.path.exists(f'{base}.{split}.json') for split in ('d', 's')):
        return None
    with open(f'{base}/log.csv') as f:
        rows = [r for r in f.read().split('\n') if r]
    header = rows[0].split(',')
    epochs = [dict(zip(header, r.split(','))) for r in rows[1:]]
    with open(f'{base}.trained') as f:
        flags = f.read().strip()
    return {'seed': seed, 'flags': flags, 'val_auc': float(epochs[-1]['val_auc']),
            'seconds': sum(float(e['seconds']) for e in epochs), **evaluation(base)}


def stats(values):
    return {'mean': st.mean(values), 'sd': st.stdev(values) if len(values) > 1 else None,
            'values': values}


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('work')
    parser.add_argument('out')
    parser.add_argument('cpu')
    parser.add_argument('--recipe', action='append', default=[])
    parser.add_argument('--ensemble', action='append', default=[])
    args = parser.parse_args()
    out = {'cpu': args.cpu, 'recipes': {}, 'ensembles': {}}
    for spec in args.recipe:
        try:
            name, rest = spec.split('=', 1)
            prefix, seeds = rest.split(':', 1)
            seeds = [int(s) for s in seeds.split(',')]
        except ValueError:
            sys.exit(f'--recipe {spec!r}: expected NAME=PREFIX:SEED,SEED,...')
        runs = [r for r in (run(args.work, prefix, s) for s in seeds) if r]
        missing = [s for s in seeds if s not in {r['seed'] for r in runs}]
        if not runs:
            print(f'{name}: no run of {prefix} finished yet (seeds {seeds})')
            continue
        recipe = {'prefix': prefix, 'runs': runs, 'missing_seeds': missing,
                  'd': stats([r['d']['auc'] for r in runs]),
                  's': stats([r['s']['auc'] for r in runs])}
        out['recipes'][name] = recipe
        d, s = recipe['d'], recipe['s']
        spread = lambda x: 'one seed' if x['sd'] is None else f"± {x['sd']:.3f}"
        print(f"{name:24} seeds {[r['seed'] for r in runs]}: D {d['mean']:.3f} {spread(d)} "
              f"{[round(v, 3) for v in d['values']]}, S {s['mean']:.3f} {spread(s)}, "
              f"validation {[round(r['val_auc'], 3) for r in runs]}, "
              f"{min(r['seconds'] for r in runs):.0f}-{max(r['seconds'] for r in runs):.0f} s"
              + (f'; seeds {missing} missing' if missing else ''))
    for name in args.ensemble:
        base = f'{args.work}/{name}'
        if not all(os.path.exists(f'{base}.{split}.json') for split in ('d', 's')):
            print(f'{name}: not evaluated yet')
            continue
        with open(f'{base}.members') as f:
            members = f.read().strip().split(',')
        e = {'members': members, **evaluation(base)}
        out['ensembles'][name] = e
        print(f"{name:24} {len(members)} members: D {e['d']['auc']:.3f} "
              f"[{e['d']['auc_ci'][0]:.3f}, {e['d']['auc_ci'][1]:.3f}], S {e['s']['auc']:.3f}")
    with open(args.out, 'w') as f:
        json.dump(out, f, indent=1)


if __name__ == '__main__':
    main()
