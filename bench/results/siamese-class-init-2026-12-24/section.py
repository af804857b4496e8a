import json, re, statistics as st
J=json.load(open('/work/main/docs/results/watertank/siamese-class-init-views.json'))
FS=json.load(open('/work/main/docs/results/watertank/fan-side-views.json'))
SS=json.load(open('/work/main/docs/results/watertank/siamese-score-mirrored.json'))
def f(x): return f'{x:.3f}'
runs={ (r['init'],r['seed']):r for r in J['runs']}
def row(init,view):
    rs=[r for r in J['runs'] if r['init']==init and r[view]['d']]
    d=[r[view]['d']['auc'] for r in rs]; s=[r[view]['s']['auc'] for r in rs]
    fpr=[r[view]['d']['fpr95'] for r in rs]
    ms=lambda v: f"{f(st.mean(v))} ± {f(st.stdev(v))}" if len(v)>1 else f"{f(v[0])} (one draw)"
    name={'default':"burn's default (PyTorch's)",'glorot':'Glorot-uniform, zero biases'}[init]
    return f"| siamese-class, {name}, {view} | {', '.join(str(r['seed']) for r in rs)} | {ms(d)} | {', '.join(f(x) for x in d)} | {ms(s)} | {st.mean(fpr):.0%} |", d, rs
lines=["| recipe (5 epochs, dropout 0.5, swaps apart) | seeds | D AUC mean ± sd | D per seed | S AUC mean ± sd | D FPR95 (mean) |","|---|---|---:|---|---:|---:|"]
data={}
for init in ('default','glorot'):
    for view in ('plain','mirrored'):
        l,d,rs=row(init,view); lines.append(l); data[(init,view)]=(d,rs)
for r in SS['runs']:
    pass
ss_plain=[r['plain']['d']['auc'] for r in SS['runs']]; ss_m=[r['mirrored']['d']['auc'] for r in SS['runs']]
ss_sp=[r['plain']['s']['auc'] for r in SS['runs']]; ss_sm=[r['mirrored']['s']['auc'] for r in SS['runs']]
lines.append(f"| siamese-score, burn's default, plain | 42, 43 | {f(st.mean(ss_plain))} ± {f(st.stdev(ss_plain))} | {', '.join(f(x) for x in ss_plain)} | {f(st.mean(ss_sp))} ± {f(st.stdev(ss_sp))} | {st.mean([r['plain']['d']['fpr95'] for r in SS['runs']]):.0%} |")
lines.append(f"| siamese-score, burn's default, mirrored | 42, 43 | {f(st.mean(ss_m))} ± {f(st.stdev(ss_m))} | {', '.join(f(x) for x in ss_m)} | {f(st.mean(ss_sm))} ± {f(st.stdev(ss_sm))} | {st.mean([r['mirrored']['d']['fpr95'] for r in SS['runs']]):.0%} |")
table='\n'.join(lines)
# epochs table
ep=["| run | validation AUC / watched D AUC after epochs 1, 2, 3, 4, 5 | epoch kept (validation) | D of the kept epoch | best watched D (epoch) |","|---|---|---|---:|---|"]
for r in J['runs']:
    if not any(e['watched_d_auc'] for e in r['epochs']): continue
    cells=', '.join(f"{e['val_auc']:.3f} / {e['watched_d_auc']:.3f}" for e in r['epochs'])
    best=max(r['epochs'],key=lambda e:e['watched_d_auc'])
    ep.append(f"| {r['init']} init, seed {r['seed']} | {cells} | {r['kept_epoch']} | {f(r['plain']['d']['auc'])} | {best['watched_d_auc']:.3f} ({best['epoch']}) |")
eptable='\n'.join(ep)
dd=data[('default','plain')][0]; dm=data[('default','mirrored')][0]
gg=data[('glorot','plain')][0]; gm=data[('glorot','mirrored')][0]
pairs=[(runs[('default',s)]['plain']['d']['auc'],runs[('glorot',s)]['plain']['d']['auc']) for s in (42,43,44) if ('default',s) in runs and ('glorot',s) in runs]
gain=[m-p for p,m in zip(dd,dm)]+[m-p for p,m in zip(gg,gm)]
sgain=[r['mirrored']['s']['auc']-r['plain']['s']['auc'] for r in J['runs'] if r['mirrored']['s']]
spairs=[(s_,(runs[('default',s_)]['plain']['s']['auc'],runs[('glorot',s_)]['plain']['s']['auc'])) for s_ in (42,43,44) if ('default',s_) in runs and ('glorot',s_) in runs]
pairs=[(s_,p) for s_,p in zip([s_ for s_ in (42,43,44) if ('default',s_) in runs and ('glorot',s_) in runs],pairs)]
watched=[r for r in J['runs'] if any(e['watched_d_auc'] for e in r['epochs'])]
fs=FS['rows']
k42=[k for k in fs if 'seed 42' in k and 'siamese' in k][0]; k43=[k for k in fs if 'seed 43' in k][0]; kt=[k for k in fs if 'two-chan' in k][0]
text=f"""## Initialisation and test-time mirroring of siamese-class (sections 2 and 4)

Issue 13's PyTorch reference (one seed) suggested that Glorot-uniform weights with zero
biases, as Keras initialised layers in 2017, take the siamese classifier off the plateau it
starts on and closer to the paper's 0.855 on D. Measured here at the paper's budget on the
committed report's pairs, each run trained with `train --watch D/test.pairs` (the test AUC
on D logged after every epoch, never used for selection) and scored plain and mirrored;
seed 42 of the default is the committed report's run. AMD EPYC Zen 3, trained beside other
work (times are not speed figures); scripts and logs:
bench/results/siamese-class-init-2026-12-24/ and watertank/siamese-class-init-views.json.

{table}

Per epoch (the committed seed-42 run was trained without `--watch`):

{eptable}

What it says:
- **Glorot did worse than the default on D on {'all' if all(g < d for _,(d,g) in pairs) else 'not all'} {len(pairs)} seeds**: {f(st.mean(gg))} ± {f(st.stdev(gg))}
  against {f(st.mean(dd))} ± {f(st.stdev(dd))}. Paired by seed, Glorot against
  the default on D: {'; '.join(f'seed {sd} {g:.3f} against {d:.3f}' for sd,(d,g) in pairs)}{' (S ' + '; '.join(f'{g:.3f} against {d:.3f}' for sd,(d,g) in spairs) + ')'}. The
  PyTorch reference's lead was about the start (no plateau): after the first epoch Glorot's
  runs validated at {', '.join(f"{runs[('glorot',sd)]['epochs'][0]['val_auc']:.3f}" for sd,_ in pairs)} against the default's {', '.join(f"{runs[('default',sd)]['epochs'][0]['val_auc']:.3f}" for sd,_ in pairs)} (seeds {', '.join(str(sd) for sd,_ in pairs)}; the
  default's seed 43 began on the plateau, obj-obj- pairs 2% right), but what counts is the
  end on unseen classes. Not made the default (two-chan-class over three seeds said the
  same, the rows above).
- **Validation on the training classes kept a late epoch; the unseen classes peaked early.**
  Validation chose epoch {', '.join(str(r['kept_epoch']) for r in watched)} of the watched runs, whose D AUC after that epoch
  was {', '.join(f"{r['plain']['d']['auc']:.3f}" for r in watched)} against their best epochs' {', '.join(f"{max(e['watched_d_auc'] for e in r['epochs']):.3f} (epoch {max(r['epochs'],key=lambda e:e['watched_d_auc'])['epoch']})" for r in watched)}: section 3's problem,
  seen epoch by epoch. The last epochs fit the seven training classes at the unseen classes'
  cost.
- **Mirroring at test time helped siamese-class on D in {f'all {len(gain)} runs' if all(x > 0 for x in gain) else f'{sum(x > 0 for x in gain)} of {len(gain)} runs'}** (two inits, {len(dd)}
  seeds each; paired gains
  {', '.join(f'{x:+.3f}' for x in gain)}; S {', '.join(f'{x:+.3f}' for x in sgain)}), as it did two-chan-class and the descriptor
  network, and rescues most of the Glorot seed 42's collapse (0.548 to {f(gm[0])}). For
  siamese-score the gain is small (+0.012 and +0.005 on D over seeds 42 and 43, -0.013 and
  -0.006 on S; watertank/siamese-score-mirrored.json). Neither reaches the paper's 0.855 and
  0.826 on D: the siamese gap stays, and one run of siamese-class mirrored is a draw between
  {f(min(dm+gm))} and {f(max(dm+gm))}.
- **Which side of the fan is not the explanation.** Split D's unseen classes lie mostly
  right of the fan's centre line (77% of their 416 boxes; the seven training classes 44%,
  Standing-bottle 100%, Shampoo-bottle 86%; watertank/fan-side-by-class.json), so a mirrored
  test object looks, by position, like a training one. But mirroring only the patches cut
  right of the centre line (every patch then seen as if on the left; by the box's position
  alone, `crates/sonarmatch-core/examples/fan_side_pairs.rs`) gains less than mirroring every
  patch: siamese-class seed 42 {f(fs[k42]['plain'])} plain, {f(fs[k42]['right_half_mirrored'])} right half mirrored, {f(fs[k42]['all_mirrored'])} all mirrored,
  {f(fs[k42]['mean_of_plain_and_mirrored'])} the mean of plain and mirrored; seed 43 {f(fs[k43]['plain'])}, {f(fs[k43]['right_half_mirrored'])}, {f(fs[k43]['all_mirrored'])}, {f(fs[k43]['mean_of_plain_and_mirrored'])};
  two-chan-class seed 42 {f(fs[kt]['plain'])} and {f(fs[kt]['right_half_mirrored'])} (watertank/fan-side-views.json). Mirroring every
  patch helps more than putting every patch on the fan's left: what the mirror adds on these
  classes is not their side alone, and why (a left-right bias of the networks against these
  classes' shapes and shadows, or the mean of two views being an ensemble) is not measured.
"""
p='/work/main/docs/results/ablations.md'
s=open(p).read()
start='<!-- siamese-class-init -->'; end='<!-- /siamese-class-init -->'
block=start+'\n'+text+end+'\n\n'
if start in s:
    i=s.index(start); j=s.index(end)+len(end)+2
    s=s[:i]+block+s[j:]
else:
    s=s.replace('## Monte Carlo dropout (section 4): no gain', block+'## Monte Carlo dropout (section 4): no gain',1)
open(p,'w').write(s)
print(text)
