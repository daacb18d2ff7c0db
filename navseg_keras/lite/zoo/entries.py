"""The zoo entries the reproduction scripts stage (experiments/stage_camvid.py, experiments/stage_general.py):
what each kind of shipped model is, in words, with the figures read from its run. One entry is one
model's fields of saved_models/zoo.yaml (navseg_keras/lite/zoo/catalog.py renders its card from them);
experiments/ship.py checks a staged entry and merges it in.
"""

DOMAINS = ("camvid", "lums_campus", "dhcn_indoor")
DOMAIN_TITLES = {"camvid": "CamVid", "lums_campus": "LUMS campus", "dhcn_indoor": "DHCN indoor"}
# the --left-out short name of a leave-one-domain-out run: its dataset
LEFT_OUT = {"dhcn": "dhcn_indoor", "lums": "lums_campus", "camvid": "camvid"}
AUGMENT = (", with the robustness augmentation (dusk and night, noise, blur, JPEG, camera roll and pitch; "
           "docs/reports/robustness.md)")
CAMVID_USE = ("A light navigable-ground mask for a robot's or drone's camera beside SLAM and control, and a "
              "baseline to fine-tune (`--init-from`). CamVid is urban driving in Cambridge by day: roads and "
              "pavements, not construction sites, gravel, mud or indoor floors. Expect it to miss ground types it "
              "has not seen and to confuse road-coloured surfaces; fine-tune on frames from the target site "
              "before relying on it, and never use the mask as the only safety layer.")
GENERAL_USE = ("A navigable-ground mask for a ground robot's camera on roads, pavements and indoor floors, and the "
               "starting point to adapt to a new site from a few labelled frames. DHCN's val frames come from the "
               "same building and video as its train frames, so its score says little about a new building; "
               "docs/reports/generalization.md says what is known of unseen sites. Never use the mask as the "
               "only safety layer.")
PEER_USE = ("As navseg_general: a navigable-ground mask on roads, pavements and indoor floors; DHCN's val frames "
            "come from the same building as its train frames. Never use the mask as the only safety layer.")
MIX = ("each dataset an equal share of the batches (`data.mix: balanced`); the mix and its augmentation (the "
       "robustness set and the camera changes: aspect ratio, white balance, gamma, vignetting, lens distortion) "
       "in `configs/general_data.yaml`")


def general_about(epochs):
    return ("saved_models/navseg_pruned (navseg-128 trained on CamVid, L1-pruned to 64 channels in stage 3 and "
            "fine-tuned 20 epochs at 512x256 taught by itself before pruning) fine-tuned as it is "
            f"{epochs} epochs on the mix at 512x256, {MIX}.")


def peer_about(what, model_name, peer):
    return (f"{what} on navseg_general's data and schedule, trained from scratch (`model.name: {model_name}`; "
            f"no pretrained weights): `configs/general_{peer}.yaml` at 256x128, then this config at 512x256; "
            f"{MIX}; int8 calibrated on the three datasets' train frames.")


def loo_about(shipped, left_out):
    name = DOMAIN_TITLES[LEFT_OUT[left_out]]
    return (f"{shipped}'s recipe on two of the three datasets (`configs/general_without_{left_out}_data.yaml`): it "
            f"never saw {name}, so its {name} score is a new-site score, and it is a parent to measure site "
            f"adaptation on {name} with (experiments/adapt_loo.sh, docs/reports/adaptation.md); int8 calibrated "
            "on the two datasets it learned from.")


def loo_use(shipped):
    return (f"A measurement model: use {shipped} on a robot, and this one to judge what a new site costs. "
            "Never use the mask as the only safety layer.")


def control_about(epochs):
    return (f"saved_models/navseg128 fine-tuned exactly as navseg_general is ({epochs} epochs at 512x256 on the "
            "mix): the comparison that shows what pruning costs on the mix (docs/reports/robustness.md, \"The "
            "general models\"); use navseg_general on a robot.")


def camvid_about(epochs, augmented):
    return f"{epochs}, Adam, cosine schedule, batch 8, seed 0{AUGMENT if augmented else ''}; CamVid's train split."


def general_scores(keras_report, int8_report):
    """An entry's scores from the fp32 and int8 ``evaluate --datasets-from`` reports."""
    return {quant: {d: {"ground_iou": report["datasets"][d]["scores"]["ground_iou"]} for d in DOMAINS}
            for quant, report in (("fp32", keras_report), ("int8", int8_report))}


def camvid_scores(keras_scores, int8_scores):
    keys = ("recall", "precision", "accuracy", "ground_iou", "mean_iou")
    return {quant: {"camvid": {k: scores[k] for k in keys}}
            for quant, scores in (("fp32", keras_scores), ("int8", int8_scores))}


def entry(name, title, purpose, quants, complexity, input_size, data, config, reproduce, about, use, evaluation,
          scores, unseen=()):
    """One model's fields of saved_models/zoo.yaml (files named as shipped: ``name.keras``, ``name_<quant>.tflite``)."""
    out = {"name": name, "title": title, "purpose": purpose,
           "files": [f"{name}.keras", *(f"{name}_{q}.tflite" for q in quants)], "input_size": input_size,
           "parameters": complexity["total_params"], "trainable_parameters": complexity.get("trainable_params"),
           "gmacs": round(complexity["macs"] / 1e9, 3), "data": list(data), "unseen": list(unseen), "config": config,
           "reproduce": reproduce, "about": about, "use": use, "evaluation": evaluation, "scores": scores}
    return {k: v for k, v in out.items() if v not in (None, [])}
