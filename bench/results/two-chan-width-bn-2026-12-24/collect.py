"""Collects run.sh's runs into one JSON file beside the preset's own seeds 7-12
(docs/results/watertank/two-chan-one-epoch.json, AMD EPYC Zen 3; seeds 7 and 8 rerun here
on the Zen 5 give the same figures) and prints the rows.
Usage: collect.py WORK_DIR OUT.json"""
import json, os, statistics as st, sys

W, OUT = sys.argv[1:3]
KEYS = ('scorer', 'auc', 'auc_ci', 'fpr95', 'accuracy', 'per_kind')
BASE = json.load(open('docs/results/watertank/two-chan-one-epoch.json'))['this']


def run(prefix, seed):
    base = f'{W}/{prefix}-{seed}'
    if not os.path.exists(f'{base}.s.json'):
        return None
    ev = {s: {k: json.load(open(f'{base}.{s}.json'))[k] for k in KEYS} for s in ('d', 's')}
    rows = [r for r in open(f'{base}/log.csv').read().split('\n') if r]
    header = rows[0].split(',')
    last = dict(zip(header, rows[-1].split(',')))
    return {'seed': seed, 'val_auc': float(last['val_auc']),
            'seconds': sum(float(dict(zip(header, r.split(',')))['seconds']) for r in rows[1:]),
            'pairs_per_s': [float(dict(zip(header, r.split(',')))['train_pairs_per_s']) for r in rows[1:]],
            **ev}


def stats(values):
    return {'mean': st.mean(values), 'sd': st.stdev(values) if len(values) > 1 else None,
            'values': values}


out = {'baseline_zen3': {'runs': BASE['runs'], 'd': BASE['d'], 's': BASE['s'],
                         'ensemble_d': BASE['ensemble-two-chan_d'], 'ensemble_s': BASE['ensemble-two-chan_s']}}
# Two epochs, seeds 7-9: the Zen 3 runs of bench/results/best-two-chan-2ep-2026-12-24.
EARLIER_2EP = json.load(open('docs/results/watertank/two-chan-two-epochs.json'))['this']['runs']
for name, prefix in (('width2', 'best-two-chan-w2'), ('rerun_here', 'best-two-chan-w1'),
                     ('batch_norm', 'best-two-chan-bn'), ('two_epochs', 'best-two-chan-2ep')):
    runs = [r for r in (run(prefix, s) for s in range(7, 13)) if r]
    if name == 'two_epochs':
        runs = EARLIER_2EP + runs
    if not runs:
        continue
    out[name] = {'runs': runs, 'd': stats([r['d']['auc'] for r in runs]),
                 's': stats([r['s']['auc'] for r in runs])}
for name, e in (('width2', 'ensemble-w2'), ('two_epochs', 'ensemble-2ep')):
    for s in 'ds':
        f = f'{W}/{e}.{s}.json'
        if name in out and os.path.exists(f):
            out[name][f'ensemble_{s}'] = {k: json.load(open(f))[k] for k in KEYS}
json.dump(out, open(OUT, 'w'), indent=1)
base = {r['seed']: r for r in BASE['runs']}
for name, o in out.items():
    line = f"{name}: seeds {[r['seed'] for r in o['runs']]} D {o['d']['mean']:.3f} ± {o['d']['sd'] or 0:.3f} " \
           f"{['%.3f' % v for v in o['d']['values']]} S {o['s']['mean']:.3f} ± {o['s']['sd'] or 0:.3f}"
    if name != 'baseline_zen3':
        diffs = [r['d']['auc'] - base[r['seed']]['d']['auc'] for r in o['runs']]
        sdiffs = [r['s']['auc'] - base[r['seed']]['s']['auc'] for r in o['runs']]
        line += f" paired D {['%+.3f' % d for d in diffs]} S {['%+.3f' % d for d in sdiffs]}"
        line += f" s/run {[round(r['seconds']) for r in o['runs'] if 'seconds' in r]}"
    for s in 'ds':
        if f'ensemble_{s}' in o:
            line += f" ensemble {s.upper()} {o[f'ensemble_{s}']['auc']:.3f}"
    print(line)
