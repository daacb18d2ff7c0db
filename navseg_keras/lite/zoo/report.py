"""The checkout's files rendered from saved_models/zoo.yaml beside the cards: the README's model table and
docs/reports/generalization.md. Every score in them is a shipped model's, as its card states it
(experiments/ship.py writes them with the cards; tests/lite/test_zoo.py fails when a file is not what the
zoo renders)."""

from pathlib import Path

from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.zoo.catalog import EVALUATIONS, ZOO_FILE, licence_short

DOMAINS = EVALUATIONS["general"][0]
REPORT = "docs/reports/generalization.md"


def _int8_summary(zoo, model):
    scores = model.scores["int8"]
    if model.evaluation == "camvid":
        return f"{scores['camvid']['ground_iou']:.4f} (CamVid only)"
    return " / ".join(f"{scores[s]['ground_iou']:.4f}" for s in EVALUATIONS["general"][0])


TABLE_BEGIN = "<!-- zoo table: generated from saved_models/zoo.yaml by experiments/ship.py -->"
TABLE_END = "<!-- end of zoo table -->"


def render_table(zoo):
    """The README's model table: each model's purpose, data, licence and int8 ground IoU."""
    lines = [TABLE_BEGIN, "",
             "| model | purpose | learned from | int8 ground IoU: CamVid / LUMS campus / DHCN indoor val | licence |",
             "|---|---|---|---|---|"]
    for m in zoo.models:
        data = " + ".join(zoo.datasets[k].title for k in m.data)
        lines.append(f"| [{m.name}](saved_models/{m.name}.md) | {m.purpose} | {data} | {_int8_summary(zoo, m)} "
                     f"| {licence_short(zoo, m)} |")
    return "\n".join([*lines, "", TABLE_END])


def replace_table(text, table):
    """``text`` with the part between the zoo table's markers replaced by ``table``."""
    if TABLE_BEGIN not in text or TABLE_END not in text:
        raise UserError(f"no zoo table markers ({TABLE_BEGIN!r} ... {TABLE_END!r}) in the README")
    head, rest = text.split(TABLE_BEGIN, 1)
    return head + table + rest.split(TABLE_END, 1)[1]


def _domain_scores(model, quant):
    """``[ground IoU per domain]`` of ``model``'s ``quant`` file, or None without all three."""
    scores = model.scores.get(quant, {})
    if not all("ground_iou" in scores.get(d, {}) for d in DOMAINS):
        return None
    return [scores[d]["ground_iou"] for d in DOMAINS]


def _learned_from(zoo, model):
    return " + ".join(zoo.datasets[k].title for k in model.data)


def mix_table(zoo):
    """Every shipped model but the leave-one-domain-out ones, each file scored on the three val splits."""
    lines = ["| model | learned from | CamVid val | LUMS campus val | DHCN indoor val | mean |",
             "|---|---|---|---|---|---|"]
    for model in zoo.models:
        if model.unseen:
            continue
        for quant in ("fp32", "int8"):
            values = _domain_scores(model, quant)
            if values is not None:
                cells = " | ".join(f"{v:.4f}" for v in values)
                lines.append(f"| [{model.name}](../../saved_models/{model.name}.md) {quant} | "
                             f"{_learned_from(zoo, model)} | {cells} | {sum(values) / len(values):.4f} |")
    return "\n".join(lines)


def left_out_table(zoo):
    """The leave-one-domain-out models' int8 scores, the domain each never saw in bold."""
    lines = ["| model (int8) | learned from | CamVid val | LUMS campus val | DHCN indoor val |", "|---|---|---|---|---|"]
    for model in zoo.models:
        values = _domain_scores(model, "int8") if model.unseen else None
        if values is not None:
            cells = " | ".join(f"**{v:.4f}**" if d in model.unseen else f"{v:.4f}"
                               for d, v in zip(DOMAINS, values, strict=True))
            lines.append(f"| [{model.name}](../../saved_models/{model.name}.md) | {_learned_from(zoo, model)} | "
                         f"{cells} |")
    return "\n".join(lines)


def _dhcn(zoo, name):
    model = next((m for m in zoo.models if m.name == name), None)
    values = _domain_scores(model, "int8") if model else None
    return f"{values[DOMAINS.index('dhcn_indoor')]:.4f}" if values else "(not shipped)"


def repo_files(zoo, repo):
    """``{path: text}`` of the checkout's files rendered from ``zoo``: the README's model table and the report."""
    readme = Path(repo) / "README.md"
    return {readme: replace_table(readme.read_text(encoding="utf-8"), render_table(zoo)),
            Path(repo) / REPORT: render_generalization(zoo)}


def repo_problems(zoo, repo):
    return [f"{path} is not what {ZOO_FILE} renders (experiments/ship.py --render rewrites it)"
            for path, text in repo_files(zoo, repo).items()
            if not path.is_file() or path.read_text(encoding="utf-8") != text]


def render_generalization(zoo):
    return DOC.format(mix=mix_table(zoo), left_out=left_out_table(zoo),
                      loo_dhcn=_dhcn(zoo, "navseg_general_without_dhcn"), pruned_dhcn=_dhcn(zoo, "navseg_pruned"))


DOC = """# Generalization: one model for streets, campus roads and indoor floors

What it shows: how well each shipped model finds the ground on three real domains, scored on each
domain's own val split (ground IoU at the labels' resolution), and what training on all three
together buys. Rendered from saved_models/zoo.yaml by `python experiments/ship.py --render`: each
row is the model's card, whose scores `navseg evaluate --model FILE --datasets-from
configs/general_data.yaml --split val` printed (the recipes: `bash experiments/general.sh`,
`bash experiments/general_peers.sh`, `bash experiments/general_robustness.sh`).

{mix}

- The CamVid models learned from one city; navseg_general learned from the three datasets together,
  each an equal share of the batches (`data.mix: balanced`, so LUMS's 420 frames are not drowned by
  the others), its best epoch chosen on the mean over the three val splits.
- navseg_general is the CamVid navseg_pruned fine-tuned as it is on the mix at 512x256 (its card says
  how): pruning and distillation happen on CamVid, the mix only fine-tunes the finished pruned model.
  The leave-CamVid-out row below must not start from a CamVid model, so it trains from scratch (12
  epochs at 256x128, pruned and self-distilled 3, one at 512x256).
- The peers on the mix (experiments/general_peers.sh) learned from the same data from scratch (12
  epochs at 256x128, one at 512x256). navseg_general had 50 CamVid epochs at 512x256 before the mix,
  so beside them it had more training: the peers started from CamVid models were not run.

## A site the model never saw: leave one domain out

The val splits above come from the same places as their train splits (DHCN's are frames of the
same video), so every row but the CamVid ones is an in-domain score. The honest estimate of a new
site is a leave-one-domain-out run: a recipe trained on two datasets, scored on the third (in bold),
int8 (`bash experiments/general_loo.sh`, configs/general_without_*). Without CamVid the recipe trains
from scratch (its CamVid start would leak the left-out domain).

{left_out}

- A new site that looks like a domain the model learned from costs a few points against the
  in-domain score above: streets without CamVid (learned from campus roads and floors), campus
  roads without LUMS. Indoor floors cost more: the recipe without DHCN scores {loo_dhcn} on the unseen
  building, its CamVid-only start (saved_models/navseg_pruned) {pruned_dhcn}: the difference is what
  fine-tuning on CamVid and campus roads does to a building neither shows. Ten labelled frames of
  the building close the gap (docs/reports/adaptation.md).
"""
