"""Collects the cosine-decay study (run.sh) into docs/results/watertank-descriptor/lr-cosine.json
and prints its Markdown table. Usage: collect.py WORK_DIR OUT.json"""
import json, os, statistics as st, sys

W, OUT = sys.argv[1], sys.argv[2]
RECIPES = {
    'best': 'the best recipe at a constant rate (siamese-descriptor, 1 epoch, weight average '
            '0.998, mirrored: `--model best` until 2026-12-24, `--lr-schedule constant` since)',
    'cosine': 'the same, `--lr-schedule cosine`',
    'cosine3': 'the same, `--lr-schedule cosine --epochs 3` (the epoch kept by validation)',
}
def evaluation(path):
    if not os.path.exists(path):
        return None
    j = json.load(open(path))
    return {k: j[k] for k in ('auc', 'auc_ci', 'fpr95', 'accuracy', 'per_kind', 'scorer')}


def epochs(run_dir):
    """Every epoch of the run from its log.csv (one row an epoch, resumes included)."""
    rows = open(os.path.join(run_dir, 'log.csv')).read().split('\n')
    header = rows[0].split(',')
    out = []
    for row in filter(None, rows[1:]):
        r = dict(zip(header, row.split(',')))
        out.append({'epoch': int(r['epoch']), 'train_loss': float(r['train_loss']),
                    'val_auc': float(r['val_auc']),
                    'watched_d_auc': float(r['watch_auc']) if r.get('watch_auc') else None,
                    'seconds': round(float(r['seconds']))})
    return out


runs = []
for recipe in RECIPES:
    for seed in (7, 8, 9, 10, 11, 12):
        base = f'{W}/{recipe}-{seed}'
        d, s = evaluation(base + '.d.json'), evaluation(base + '.s.json')
        if d is None or s is None:
            continue
        log = epochs(base)
        kept = max(log, key=lambda e: e['val_auc'])['epoch'] if log else None
        runs.append({'recipe': recipe, 'seed': seed, 'epochs': log, 'kept_epoch': kept,
                     'd': d, 's': s})


def stats(values):
    return {'n': len(values), 'mean': st.mean(values) if values else None,
            'sd': st.stdev(values) if len(values) > 1 else None, 'values': values}


summary = {}
for recipe in RECIPES:
    rs = [r for r in runs if r['recipe'] == recipe]
    summary[recipe] = {s: stats([r[s]['auc'] for r in rs]) for s in ('d', 's')}
    summary[recipe]['fpr95_d'] = stats([r['d']['fpr95'] for r in rs])
    summary[recipe]['seeds'] = [r['seed'] for r in rs]
ensembles = {}
for recipe in ('best', 'cosine'):
    e = {s: evaluation(f'{W}/ensemble-{recipe}.{s}.json') for s in ('d', 's')}
    if all(e.values()):
        ensembles[recipe] = {'members': [f'{recipe}-{seed}' for seed in range(7, 13)], **e}
json.dump({
    'what': 'cosine learning-rate decay on the best recipe, the committed report\'s pairs '
            '(seed 42; split D tests the unseen classes Valve, Shampoo-bottle, Standing-bottle); '
            'every run scored as it records (mirrored); watched_d_auc is the D test AUC logged '
            'after each epoch by train --watch, never used for selection',
    'commands': ['bench/results/lr-cosine-2026-12-24/run.sh PAIRS_DIR WORK_DIR BINARY '
                 '(seeds 7-9; then best:10 cosine:10 ... cosine:12 cosine3:8)',
                 'bench/results/lr-cosine-2026-12-24/ensembles.sh PAIRS_DIR WORK_DIR BINARY'],
    'host': 'AMD EPYC family 25 model 1 (Zen 3, AVX2, no AVX-512), 2 cores, kernel 6.18.44; '
            'binary of commit 0ad2b34; seeds 7-9 trained beside a siamese-class training '
            '(times not speed figures), seeds 10-12 alone',
    'date': '2026-12-24',
    'ensembles': ensembles,
    'recipes': RECIPES, 'runs': runs, 'summary': summary,
}, open(OUT, 'w'), indent=1)


def cell(x):
    if x['mean'] is None:
        return '-'
    return f"{x['mean']:.3f}" + (f" ± {x['sd']:.3f}" if x['sd'] is not None else '')


print('| recipe | seeds | D AUC mean ± sd | D per seed | S AUC mean ± sd | D FPR95 (mean) | seconds an epoch |')
print('|---|---|---:|---|---:|---:|---|')
for recipe, what in RECIPES.items():
    rs = [r for r in runs if r['recipe'] == recipe]
    if not rs:
        continue
    sm = summary[recipe]
    secs = [e['seconds'] for r in rs for e in r['epochs']]
    print(f"| {what} | {', '.join(str(r['seed']) for r in rs)} | {cell(sm['d'])} | "
          f"{', '.join('%.3f' % r['d']['auc'] for r in rs)} | {cell(sm['s'])} | "
          f"{sm['fpr95_d']['mean']:.0%} | {min(secs)}-{max(secs)} |")
for r in runs:
    if len(r['epochs']) > 1:
        print(r['recipe'], r['seed'], 'kept', r['kept_epoch'],
              [(e['epoch'], e['val_auc'], e['watched_d_auc']) for e in r['epochs']])
for recipe, e in ensembles.items():
    print('ensemble', recipe, round(e['d']['auc'], 4), e['d']['auc_ci'], 'S', round(e['s']['auc'], 4))
