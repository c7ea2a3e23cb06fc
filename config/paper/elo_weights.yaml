# The ELo search results: the paper's tables (as printed, with their column headers) and the authors' released
# artefacts (LostXine/elo-sac main f1a96b3 and branch v2 cf79b98; LostXine/elo-rainbow main 574fd46).
# Weights are log10 for v2/v3 (<= -4 is off) and linear for ELo-SAC and ELo-Rainbow. m_rl is the crop of the RL
# view (rl_aug.magnitude), m_ssl the crop of the SSL view (ssl_aug.magnitude).
paper_tables:
  tab:elodmc:    # ELo-SAC, cheetah-run; "Online Aug. m1" = 87, "Target Aug. m2" = 86
    preset: elo-sac
    scale: linear
    weights: {curl: 0.0, byol: 0.288, predict-fr: 0.628, extract-ar: 0.0, ae: 0.0, rotation-cls: 0.009}
    m_rl: 87
    m_ssl: 86
  tab:elodmc2:   # ELo-SACv2, cheetah-run, as printed under the headers
    preset: elo-sac-v2-paper-table
    scale: log10
    weights: {curl: -3.309, dino: -0.562, predict-fr-balanced: 1.272, extract-ar-balanced: -0.772, ae: -3.904,
              rotation-cls: 0.344}
    m_rl: 88
    m_ssl: 91
  tab:elodmc3:   # ELo-SACv3, six tasks, as printed under the headers
    preset: elo-sac-v3-paper-table
    scale: log10
    weights: {curl: -2.304, dino: -4.0, predict-fr-balanced: -2.989, extract-ar-balanced: 0.103, ae: -1.722,
              rotation-cls: -3.481}
    m_rl: 88
    m_ssl: 89
  tab:eloatari:  # ELo-Rainbow, Frostbite
    preset: elo-rainbow
    scale: linear
    weights: {byol: 0.250, predict-f: 1.054, extract-r: 2.280, ae: 0.953, rotation-cls: 0.591}
# The code's loss order (elo_sac.py EloCombo.compute_loss; the v2 and v3 servers' dimension order after m1, m2).
code_loss_order: [curl, dino, ae, predict-fr-balanced, extract-ar-balanced, rotation-cls]
released:
  top8.json:     # elo-sac main, server/top8.json: "the combination reported in the paper" (README)
    preset: elo-sac-v3
    data: [89, 88, -2.3043919075199395, -4.0, -2.9885229073737163, 0.10306181608151821, -1.7217535650312956,
           -3.480550534179712]   # [m1 = SSL view, m2 = RL view, log10 weights in code_loss_order]
  evol_rl.npy:   # elo-sac v2, save_server/evol_rl.npy: the PSO state's global best (cheetah IQM 435.97)
    preset: elo-sac-v2-released
    data: [86, 87, -4.0, -3.769, -4.0, -3.497, -4.0, -3.993]   # decoded: clip(u, 0, 1), int(84 + 32 u), -4 + 8 u
  elo-rainbow g_best:   # the Rainbow server's global best (official_code_notes, sec. 5): the same as tab:eloatari
    preset: elo-rainbow
    weights: {predict-f: 1.054, extract-r: 2.280, byol: 0.250, ae: 0.953, rotation-cls: 0.591}
# ELo code head widths (elo_sac.py): RotationCLS Linear(50, 50); Predict-FR's action embedding Linear(|A|, 256).
head_widths: {rotation-cls: {hidden_dim: 50}, predict-fr-balanced: {embed_dim: 256}}
render_size: 116   # every ELo-SAC script: --pre_transform_image_size 116
