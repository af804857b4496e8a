"""Collects run.sh's and run2.sh's runs and ensembles into one JSON file and prints the rows.
Every run here trained on this CPU (an AMD EPYC Zen 5) with the same pairs; the plain
best-two-chan's seeds 7 and 8 come from bench/results/two-chan-width-bn-2026-12-24 (same
WORK folder, same CPU), the batch-normalised runs' from there too.
Usage: collect.py WORK_DIR OUT.json (run from the repository root)"""
import json, os, statistics as st, sys

W, OUT = sys.argv[1:3]
KEYS = ('scorer', 'auc', 'auc_ci', 'fpr95', 'accuracy', 'per_kind')
SEEDS = range(7, 13)


def evaluation(base):
    return {s: {k: json.load(open(f'{base}.{s}.json'))[k] for k in KEYS} for s in ('d', 's')}


def run(prefix, seed):
    base = f'{W}/{prefix}-{seed}'
    if not os.path.exists(f'{base}.s.json'):
        return None
    rows = [r for r in open(f'{base}/log.csv').read().split('\n') if r]
    header = rows[0].split(',')
    records = [dict(zip(header, r.split(','))) for r in rows[1:]]
    return {'seed': seed, 'val_auc': float(records[-1]['val_auc']),
            'val_loss': float(records[-1]['val_loss']),
            'seconds': sum(float(r['seconds']) for r in records), **evaluation(base)}


def stats(values):
    return {'mean': st.mean(values), 'sd': st.stdev(values) if len(values) > 1 else None,
            'values': values}


out = {'cpu': 'AMD EPYC family 26 model 2 (Zen 5, AVX-512), 2 cores', 'recipes': {}, 'ensembles': {}}
for name, prefix in (('best', 'best'), ('best_two_chan', 'best-two-chan-w1'),
                     ('best_two_chan_bn', 'best-two-chan-bn'),
                     ('best_two_chan_bn_recomputed', 'best-two-chan-bn-rc'),
                     ('best_bn_recomputed', 'best-bn-rc'),
                     ('best_two_chan_bn_recomputed_2_epochs', 'best-two-chan-bn-rc-2ep')):
    runs = [r for r in (run(prefix, s) for s in SEEDS) if r]
    if runs:
        out['recipes'][name] = {'runs': runs, 'd': stats([r['d']['auc'] for r in runs]),
                                's': stats([r['s']['auc'] for r in runs])}
for name in ('best-six', 'two-chan-six', 'bn-six', 'bn-rc-six', 'presets-twelve',
             'presets-bn-twelve', 'presets-bn-rc-twelve'):
    base = f'{W}/ensembles/{name}'
    if os.path.exists(f'{base}.s.json'):
        out['ensembles'][name] = {'members': open(f'{base}.members').read().strip().split(','),
                                  **evaluation(base)}
json.dump(out, open(OUT, 'w'), indent=1)
def by_seed(name):
    return {r['seed']: r for r in out['recipes'].get(name, {}).get('runs', [])}


PAIRED = {'best_two_chan_bn_recomputed': ['best_two_chan_bn', 'best_two_chan'],
          'best_bn_recomputed': ['best'], 'best_two_chan_bn': ['best_two_chan'],
          'best_two_chan_bn_recomputed_2_epochs': ['best_two_chan_bn_recomputed']}
for name, o in out['recipes'].items():
    line = (f"{name}: seeds {[r['seed'] for r in o['runs']]} D {o['d']['mean']:.3f} ± "
            f"{o['d']['sd'] or 0:.3f} {['%.3f' % v for v in o['d']['values']]} "
            f"S {o['s']['mean']:.3f} ± {o['s']['sd'] or 0:.3f} {['%.3f' % v for v in o['s']['values']]} "
            f"val {['%.3f' % r['val_auc'] for r in o['runs']]} val loss {['%.3f' % r['val_loss'] for r in o['runs']]} "
            f"s/run {[round(r['seconds']) for r in o['runs']]}")
    for against in PAIRED.get(name, []):
        other = by_seed(against)
        for s in 'ds':
            line += (f" paired {s.upper()} against {against} "
                     f"{['%+.3f' % (r[s]['auc'] - other[r['seed']][s]['auc']) for r in o['runs'] if r['seed'] in other]}")
    print(line)
for name, e in out['ensembles'].items():
    print(f"{name} ({len(e['members'])}): D {e['d']['auc']:.3f} {['%.3f' % v for v in e['d']['auc_ci']]} "
          f"FPR95 {e['d']['fpr95']:.3f} S {e['s']['auc']:.3f}")
