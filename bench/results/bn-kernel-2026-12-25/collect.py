"""Collects run.sh's, run2.sh's and run3.sh's runs and ensembles into one JSON file and prints the rows.
Every run trained on an AMD EPYC Zen 5 with the committed report's pairs.
Usage: collect.py WORK_DIR OUT.json (run from the repository root)"""
import json, os, statistics as st, sys

W, OUT = sys.argv[1:3]
KEYS = ('scorer', 'auc', 'auc_ci', 'fpr95', 'accuracy', 'per_kind')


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
            'seconds': sum(float(r['seconds']) for r in records), **evaluation(base)}


def stats(values):
    return {'mean': st.mean(values), 'sd': st.stdev(values) if len(values) > 1 else None,
            'values': values}


out = {'cpu': 'AMD EPYC family 26 model 2 (Zen 5, AVX-512), 2 cores', 'recipes': {}, 'ensembles': {}}
for name, prefix in (('best', 'bnk'), ('best_width_2', 'bnk-w2'), ('best_flip', 'bnk-flip'),
                     ('two_chan_score_bn_recomputed', 'bnk-score'), ('best_lr_2e-3', 'bnk-lr2e-3'),
                     ('best_lr_5e-4', 'bnk-lr5e-4'), ('best_batch_64', 'bnk-b64')):
    runs = [r for r in (run(prefix, s) for s in range(7, 13)) if r]
    if not runs:
        continue
    out['recipes'][name] = {'runs': runs,
                            'd': stats([r['d']['auc'] for r in runs]),
                            's': stats([r['s']['auc'] for r in runs])}
    r = out['recipes'][name]
    print(f"{name:14} seeds {[x['seed'] for x in runs]}: D {r['d']['mean']:.3f} ± {r['d']['sd'] or 0:.3f} "
          f"{[round(v, 3) for v in r['d']['values']]}, S {r['s']['mean']:.3f} ± {r['s']['sd'] or 0:.3f}, "
          f"{min(x['seconds'] for x in runs):.0f}-{max(x['seconds'] for x in runs):.0f} s")
for name in ('best-six', 'best-nine', 'best-nine-descriptor-three', 'best-six-score-three'):
    base = f'{W}/{name}'
    if os.path.exists(f'{base}.s.json'):
        out['ensembles'][name] = {'members': open(f'{base}.members').read().strip().split(','), **evaluation(base)}
        e = out['ensembles'][name]
        print(f"{name}: D {e['d']['auc']:.3f} {e['d']['auc_ci']}, S {e['s']['auc']:.3f}")
json.dump(out, open(OUT, 'w'), indent=1)
