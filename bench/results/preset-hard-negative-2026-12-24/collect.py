"""Collects a study's runs (run.sh here, or bench/results/two-chan-short-2026-12-24's) and,
for comparison, the preset's own runs of the same seeds (bench/results/lr-cosine-2026-12-24's
work folder) into one JSON file; prints the rows.
Usage: collect.py WORK_DIR BASELINE_WORK_DIR OUT.json RUN_PREFIX BASELINE_PREFIX SEED..."""
import glob, json, os, statistics as st, sys

W, BW, OUT, PREFIX, BASE = sys.argv[1:6]
SEEDS = [int(s) for s in sys.argv[6:]]
KEYS = ('scorer', 'auc', 'auc_ci', 'fpr95', 'accuracy', 'per_kind')


def run(work, prefix, seed):
    base = f'{work}/{prefix}-{seed}'
    ev = {s: {k: json.load(open(f'{base}.{s}.json'))[k] for k in KEYS} for s in ('d', 's')}
    rows = open(f'{base}/log.csv').read().split('\n')
    header = rows[0].split(',')
    last = dict(zip(header, rows[-2].split(',') if rows[-1] == '' else rows[-1].split(',')))
    return {'seed': seed, 'val_auc': float(last['val_auc']), **ev}


def stats(values):
    return {'mean': st.mean(values), 'sd': st.stdev(values) if len(values) > 1 else None,
            'values': values}


out = {}
for name, work, prefix in (('this', W, PREFIX), ('baseline', BW, BASE)):
    runs = [run(work, prefix, s) for s in SEEDS if os.path.exists(f'{work}/{prefix}-{s}.s.json')]
    out[name] = {'runs': runs, 'd': stats([r['d']['auc'] for r in runs]),
                 's': stats([r['s']['auc'] for r in runs])}
    # Every ensemble run.sh evaluated (ensemble.d.json, ensemble-NAME.s.json, ...).
    if name == 'this':
        for f in sorted(glob.glob(f'{work}/ensemble*.json')):
            key = os.path.basename(f)[:-len('.json')].replace('.', '_')
            out[name][key] = {k: json.load(open(f))[k] for k in KEYS}
json.dump(out, open(OUT, 'w'), indent=1)
for name, o in out.items():
    print(name, [r['seed'] for r in o['runs']], 'D %.3f ± %.3f' % (o['d']['mean'], o['d']['sd'] or 0),
          ['%.3f' % v for v in o['d']['values']], 'S %.3f ± %.3f' % (o['s']['mean'], o['s']['sd'] or 0),
          ['%.3f' % v for v in o['s']['values']], 'val', ['%.3f' % r['val_auc'] for r in o['runs']],
          'obj-obj- acc', ['%.2f' % r['d']['per_kind']['obj-obj-'] for r in o['runs']],
          'FPR95', ['%.2f' % r['d']['fpr95'] for r in o['runs']])
    for k, e in o.items():
        if k.startswith('ensemble'):
            print(' ', k, round(e['auc'], 4), [round(x, 3) for x in e['auc_ci']])
