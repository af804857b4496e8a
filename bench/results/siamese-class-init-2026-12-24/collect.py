import json, os, re, statistics as st
B='/work/bg'; R='/work/rep-1223/work/runs'
def ev(path):
    if not os.path.exists(path): return None
    j=json.load(open(path)); return {k:j[k] for k in ('auc','auc_ci','fpr95','accuracy','per_kind')}
def epochs(log):
    out=[]
    if not os.path.exists(log): return out
    for l in open(log):
        m=re.match(r'epoch (\d+)/5: .*\| val loss [\d.]+ acc [\d.]+ \(obj-obj\+ ([\d.]+), obj-obj- ([\d.]+), obj-bg- ([\d.]+)\) AUC ([\d.]+)(?: \| watched AUC ([\d.]+))?',l)
        if m: out.append({'epoch':int(m[1]),'val_auc':float(m[5]),'val_obj_obj_pos':float(m[2]),'val_obj_obj_neg':float(m[3]),'watched_d_auc':float(m[6]) if m[6] else None})
    return out
runs=[]
for init in ('default','glorot'):
    for seed in (42,43,44):
        if init=='default' and seed==42:
            step=json.load(open('/work/main/docs/results/watertank/steps/siamese-class.json'))
            plain={s:{k:step[s][k] for k in ('auc','auc_ci','fpr95','accuracy','per_kind')} for s in ('d','s')}
            log=[{'epoch':i+1,'val_auc':float(l.split(',')[5]),'watched_d_auc':None} for i,l in enumerate(open(R+'/siamese-class/log.csv').read().split('\n')[1:]) if l]
            src="the committed report's run (docs/results/watertank, its log.csv)"
        else:
            base=f'{B}/sc-{init}-{seed}'
            if not os.path.exists(base+'.s.json'): continue
            plain={'d':ev(base+'.d.json'),'s':ev(base+'.s.json')}
            log=epochs(base+'.log'); src='this study'
        mir={s:ev(f'{B}/views-sc-{init}-{seed}.mirrored.{s}.json') for s in ('d','s')}
        kept=max(log,key=lambda e:e['val_auc'])['epoch'] if log else None
        runs.append({'init':init,'seed':seed,'source':src,'epochs':log,'kept_epoch':kept,'plain':plain,'mirrored':mir})
def summ(vals):
    vals=[v for v in vals if v is not None]
    return {'n':len(vals),'mean':st.mean(vals) if vals else None,'sd':st.stdev(vals) if len(vals)>1 else None,'values':vals}
summary={}
for init in ('default','glorot'):
    rs=[r for r in runs if r['init']==init]
    for view in ('plain','mirrored'):
        for s in ('d','s'):
            summary[f'{init}.{view}.{s}']=summ([r[view][s]['auc'] if r[view][s] else None for r in rs])
out={'what':'siamese-class on the committed report\'s pairs (seed 42; split D trains on seven classes, tests on Valve, Shampoo-bottle, Standing-bottle): Glorot-uniform weights with zero biases against burn\'s default (PyTorch\'s) initialisation, the paper\'s budget (5 epochs, batch 128, Adam 1e-3, dropout 0.5, swaps apart), each run scored plain and mirrored (`--scorer mirrored:RUN`); watched_d_auc is the test AUC on D logged after each epoch by `train --watch`, never used for selection',
 'commands':['bench/results/siamese-class-init-2026-12-24/init.sh','bench/results/siamese-class-init-2026-12-24/views.sh'],
 'host':'AMD EPYC family 25 model 1 (Zen 3, AVX2), 2 cores, kernel 6.18.44; binary of commit 670bcef (training) and 8b42120 (evaluation); trained beside other work: times are not speed figures','date':'2026-12-24',
 'runs':runs,'summary':summary}
json.dump(out,open('/work/main/docs/results/watertank/siamese-class-init-views.json','w'),indent=1)
for k,v in summary.items(): print(k, v['n'], None if v['mean'] is None else round(v['mean'],4), None if v['sd'] is None else round(v['sd'],4), [round(x,4) for x in v['values']])
