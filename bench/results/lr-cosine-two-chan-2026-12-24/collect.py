"""Collects the two-chan-class cosine-decay study (run.sh, ensembles.sh) into
docs/results/watertank/two-chan-lr-cosine.json and prints its Markdown rows.
Usage: collect.py WORK_DIR OUT.json"""
import json, os, statistics as st, sys

W, OUT = sys.argv[1], sys.argv[2]
SCHEDULES = ('constant', 'cosine')
SEEDS = (7, 8, 9)
KEYS = ('scorer', 'auc', 'auc_ci', 'fpr95', 'accuracy', 'per_kind')


def evaluations(path):
    """The run as trained and mirrored at test time, from one evaluate --json array."""
    if not os.path.exists(path):
        return None
    plain, mirrored = json.load(open(path))
    return {'plain': {k: plain[k] for k in KEYS}, 'mirrored': {k: mirrored[k] for k in KEYS}}


def epochs(run_dir):
    rows = open(os.path.join(run_dir, 'log.csv')).read().split('\n')
    header = rows[0].split(',')
    out = []
    for row in filter(None, rows[1:]):
        r = dict(zip(header, row.split(',')))
        out.append({'epoch': int(r['epoch']), 'val_auc': float(r['val_auc']),
                    'watched_d_auc': float(r['watch_auc']) if r.get('watch_auc') else None,
                    'seconds': round(float(r['seconds']))})
    return out


def stats(values):
    return {'mean': st.mean(values) if values else None,
            'sd': st.stdev(values) if len(values) > 1 else None, 'values': values}


runs = []
for schedule in SCHEDULES:
    for seed in SEEDS:
        base = f'{W}/{schedule}-{seed}'
        d, s = evaluations(base + '.d.json'), evaluations(base + '.s.json')
        if d is None or s is None:
            continue
        log = epochs(base)
        kept = max(log, key=lambda e: e['val_auc'])['epoch']
        peak = max(log, key=lambda e: e['watched_d_auc'])['epoch']
        runs.append({'schedule': schedule, 'seed': seed, 'epochs': log, 'kept_epoch': kept,
                     'watched_d_peak_epoch': peak, 'd': d, 's': s})

summary = {}
for schedule in SCHEDULES:
    rs = [r for r in runs if r['schedule'] == schedule]
    summary[schedule] = {f'{split}_{view}': stats([r[split][view]['auc'] for r in rs])
                         for split in ('d', 's') for view in ('plain', 'mirrored')}
    summary[schedule]['seeds'] = [r['seed'] for r in rs]
ensembles = {}
for name in ('constant', 'cosine', 'architectures'):
    e = {}
    for split in ('d', 's'):
        path = f'{W}/ensemble-{name}.{split}.json'
        if os.path.exists(path):
            j = json.load(open(path))
            e[split] = {k: j[k] for k in KEYS}
    if len(e) == 2:
        ensembles[name] = e

json.dump({
    'what': 'cosine learning-rate decay for two-chan-class at its default recipe (5 epochs, '
            'batch 128, Adam 1e-3, dropout 0.5, epoch kept by validation AUC), against the '
            'constant rate, seeds 7-9, the committed report\'s pairs (seed 42); each run '
            'evaluated as trained (plain) and mirrored at test time; watched_d_auc is the D '
            'test AUC logged after each epoch by train --watch, never used for selection; '
            'ensembles mirrored at test time, "architectures" = the three cosine two-chan-class '
            'runs and the six cosine --model best descriptor runs of '
            'docs/results/watertank-descriptor/lr-cosine.json (seeds 7-12)',
    'commands': ['bench/results/lr-cosine-two-chan-2026-12-24/run.sh PAIRS_DIR WORK_DIR BINARY',
                 'bench/results/lr-cosine-two-chan-2026-12-24/ensembles.sh PAIRS_DIR WORK_DIR '
                 'DESCRIPTOR_WORK_DIR BINARY'],
    'host': 'AMD EPYC family 25 model 1 (Zen 3, AVX2, no AVX-512), 2 cores, kernel 6.18.44; '
            'binary of commit 5461a98; trained beside a reproduce step and builds (times are '
            'not speed figures)',
    'date': '2026-12-24',
    'runs': runs, 'summary': summary, 'ensembles': ensembles,
}, open(OUT, 'w'), indent=1)


def cell(x):
    if x['mean'] is None:
        return '-'
    return f"{x['mean']:.3f}" + (f" ± {x['sd']:.3f}" if x['sd'] is not None else '')


for schedule in SCHEDULES:
    sm = summary[schedule]
    rs = [r for r in runs if r['schedule'] == schedule]
    print(f"| two-chan-class, {schedule} | {', '.join(map(str, sm['seeds']))} | "
          f"{cell(sm['d_plain'])} | {', '.join('%.3f' % r['d']['plain']['auc'] for r in rs)} | "
          f"{cell(sm['d_mirrored'])} | {', '.join('%.3f' % r['d']['mirrored']['auc'] for r in rs)} | "
          f"{cell(sm['s_plain'])} | {cell(sm['s_mirrored'])} |")
for r in runs:
    print(r['schedule'], r['seed'], 'kept', r['kept_epoch'], 'D peak', r['watched_d_peak_epoch'],
          [(e['epoch'], round(e['val_auc'], 3), round(e['watched_d_auc'], 3)) for e in r['epochs']])
for name, e in ensembles.items():
    print('ensemble', name, round(e['d']['auc'], 4), [round(x, 3) for x in e['d']['auc_ci']],
          'S', round(e['s']['auc'], 4))
