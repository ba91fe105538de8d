"""Golden keys: the identity of a run and the key of a cached packing, pinned as literals.

A run file is found again by its :attr:`RunSpec.key` (the hash of :meth:`RunSpec.identity`), a
checkpoint folder by its lineage id, and a prepared packing by the hash of
:func:`dem_core.preparation.cache.key_payload`. Each literal below was computed once, from the
code before the entrance was reorganised; a change that moves any of them orphans finished runs
or cached packings, so it must be deliberate (and bump a version), never a side effect.

The payload's ``physics_source`` (a digest of the physics modules' source) is replaced by a fixed
string here: it moves on purpose whenever that code is edited, and invalidates the cache then.
"""

from __future__ import annotations

import pytest

from agents.sweeps.run import RunSpec
from dem_core import load_config
from dem_core.preparation.cache import cache_path, key_payload, resolve_packing_fraction
from dem_core.preparation.packing import PackingProtocol
from dem_core.support.hashing import json_hash, to_json

#: Representative run specs: the presets, phi, the rules (one per kind too), dt, the policy.
SPECS: dict[str, dict] = {
    "small_default": dict(packing_fraction=0.807, omega=100.0, F0=0.8),
    "paper_seed3": dict(
        packing_fraction=0.76, omega=60.0, F0=1.5, seed=3, preset="paper", time_cap=2.0
    ),
    "stop_rule_per_kind": dict(
        packing_fraction=0.79, omega=100.0, F0=0.8, basal_rule="stop", intruder_basal_rule="coulomb"
    ),
    "half_dt": dict(
        packing_fraction=0.807,
        omega=100.0,
        F0=0.8,
        overrides={"time_step": 1.6e-6},
        packing_time_step=3.2e-6,
        packing_basal_rule="coulomb",
        basal_rule="coulomb_before_drive",
    ),
    "constant_push": dict(
        packing_fraction=0.80,
        omega=55.0,
        F0=1.0,
        policy="constant",
        initial_speed=0.05,
        packing_protocol={"growth_stages": 20, "steps_per_stage": 200, "relax_steps": 2000},
    ),
}

#: What each spec's keys were on the code before the change.
RUNS: dict[str, dict[str, str]] = {
    "small_default": {
        "identity": (
            '{"F0":0.8,"contact_every":375,"control_steps":625,"histogram_bins":50,"jam_min_progr'
            'ess":0.0001,"jam_window":1.0,"omega":100.0,"overrides":{},"packing_fraction":0.807,"'
            'packing_protocol":{},"policy":"sinusoid","preset":"small","sample_every":125,"seed":'
            '0,"time_cap":0.3}'
        ),
        "key": "6d5e41896b806ce9831a20baf0458f44f1e41e696ccb0955f5bd6858cdcdf6aa",
        "run_id": "small_phi0.807_F0.8_w100_sinusoid_s0_6d5e4189",
        "lineage_id": "small_phi0.807_F0.8_w100_sinusoid_s0_fb117058",
        "packing_payload_hash": "75243cc223fffa6e2be22e94386cb161d1d17a6d4444093b3a9892a89dc8f214",
        "cache_name": "small-phi0.807-seed0",
    },
    "paper_seed3": {
        "identity": (
            '{"F0":1.5,"contact_every":375,"control_steps":625,"histogram_bins":50,"jam_min_progr'
            'ess":0.0001,"jam_window":1.0,"omega":60.0,"overrides":{},"packing_fraction":0.76,"pa'
            'cking_protocol":{},"policy":"sinusoid","preset":"paper","sample_every":125,"seed":3,'
            '"time_cap":2.0}'
        ),
        "key": "d26cccffe8cea7882ac8e370d389680b0ceb0d60c093f4816574caac4334e3bf",
        "run_id": "paper_phi0.76_F1.5_w60_sinusoid_s3_d26cccff",
        "lineage_id": "paper_phi0.76_F1.5_w60_sinusoid_s3_5da2f9f4",
        "packing_payload_hash": "67915e4ccd07808852b4e075d548070766260791d1cbd28aade37be8f19c4bf9",
        "cache_name": "paper-phi0.76-seed3",
    },
    "stop_rule_per_kind": {
        "identity": (
            '{"F0":0.8,"basal_rule":"stop","contact_every":375,"control_steps":625,"histogram_bin'
            's":50,"intruder_basal_rule":"coulomb","jam_min_progress":0.0001,"jam_window":1.0,"om'
            'ega":100.0,"overrides":{},"packing_fraction":0.79,"packing_protocol":{},"policy":"si'
            'nusoid","preset":"small","sample_every":125,"seed":0,"time_cap":0.3}'
        ),
        "key": "ec637e49f6049d4b6c81ad4ee593acc3131f25433d8a84ef8da483a07130b8df",
        "run_id": "small_phi0.79_F0.8_w100_sinusoid_stop_int-coulomb_s0_ec637e49",
        "lineage_id": "small_phi0.79_F0.8_w100_sinusoid_stop_int-coulomb_s0_f5f382aa",
        "packing_payload_hash": "08d25990313b79b0a91d89bbcf2d85d05689a90b560029bf4b5aa4417389d512",
        "cache_name": "small-phi0.79-seed0",
    },
    "half_dt": {
        "identity": (
            '{"F0":0.8,"basal_rule":"coulomb_before_drive","contact_every":375,"control_steps":62'
            '5,"histogram_bins":50,"jam_min_progress":0.0001,"jam_window":1.0,"omega":100.0,"over'
            'rides":{"time_step":1.6e-06},"packing_basal_rule":"coulomb","packing_fraction":0.807'
            ',"packing_protocol":{},"packing_time_step":3.2e-06,"policy":"sinusoid","preset":"sma'
            'll","sample_every":125,"seed":0,"time_cap":0.3}'
        ),
        "key": "4607494e51b41f94b0da7cc6a29fcc2c91efef34f329cd878d0620a263315bd5",
        "run_id": "small_phi0.807_F0.8_w100_sinusoid_coulomb_before_drive_s0_4607494e",
        "lineage_id": "small_phi0.807_F0.8_w100_sinusoid_coulomb_before_drive_s0_73f3fe1d",
        "packing_payload_hash": "75243cc223fffa6e2be22e94386cb161d1d17a6d4444093b3a9892a89dc8f214",
        "cache_name": "small-phi0.807-seed0",
    },
    "constant_push": {
        "identity": (
            '{"F0":1.0,"contact_every":375,"control_steps":625,"histogram_bins":50,"initial_speed'
            '":0.05,"jam_min_progress":0.0001,"jam_window":1.0,"omega":0.0,"overrides":{},"packin'
            'g_fraction":0.8,"packing_protocol":{"growth_stages":20,"relax_steps":2000,"steps_per'
            '_stage":200},"policy":"constant","preset":"small","sample_every":125,"seed":0,"time_'
            'cap":0.3}'
        ),
        "key": "9ce76e3356a858b3597c0a4c37c7c3d472297b11514afe30d3429ec0fb7e7753",
        "run_id": "small_phi0.8_F1_w0_constant_s0_9ce76e33",
        "lineage_id": "small_phi0.8_F1_w0_constant_s0_2ae4242d",
        "packing_payload_hash": "61ca709e67829933fcaa38c3c095d38a5da603c330e23a01618de9150dfeb025",
        "cache_name": "small-phi0.8-seed0",
    },
}

#: Packings: (preset, phi (None: the default), seed, config overrides).
CACHE: dict[str, tuple] = {
    "small_0.807_s0": ("small", None, 0, {}),
    "small_0.76_s2_rule_bd": (
        "small",
        0.76,
        2,
        {"basal_friction": {"rule": "coulomb_before_drive"}},
    ),
    "small_0.82_per_kind": (
        "small",
        0.82,
        1,
        {"basal_friction": {"rule": "stop", "intruder_rule": "coulomb"}},
    ),
    "small_same_kind_rule": (
        "small",
        0.80,
        0,
        {"basal_friction": {"rule": "stop", "intruder_rule": "stop"}},
    ),
    "paper_0.806_dt": ("paper", 0.806, 0, {"time_step": 1.6e-6}),
}

#: Each packing's key payload (physics_source pinned) and its hash.
PAYLOADS: dict[str, dict[str, str]] = {
    "small_0.807_s0": {
        "payload": (
            '{"algorithm_version":3,"config":{"basal_friction":{"grain":{"dynamic":0.4,"static":0'
            '.7},"gravity":9.81,"intruder":{"dynamic":0.7,"static":0.7},"rule":"coulomb","speed_t'
            'hreshold":0.0005,"spin_torque":false},"box":{"length_x":0.12,"length_y":0.08,"wall_m'
            'aterial":"glass"},"contacts":{"grain_grain":{"friction":1.2,"restitution":0.3},"grai'
            'n_intruder":{"friction":1.8,"restitution":0.7},"grain_wall":{"friction":0.4,"restitu'
            'tion":0.7},"intruder_wall":{"friction":0.4,"restitution":0.7}},"counts":{"large":190'
            ',"small":298},"grains":{"height":0.0032,"material":"polyurethane","species":{"large"'
            ':{"diameter":0.005},"small":{"diameter":0.004}}},"intruder":{"diameter":0.016,"heigh'
            't":0.0036,"material":"steel","start":[-0.04,0.0],"target_x":0.04},"materials":{"glas'
            's":{"density":2500.0,"poisson_ratio":0.23,"youngs_modulus":64000000000.0},"polyureth'
            'ane":{"density":1280.0,"poisson_ratio":0.5,"youngs_modulus":4140000.0},"steel":{"den'
            'sity":7800.0,"poisson_ratio":0.29,"youngs_modulus":1960000000.0}},"numerics":{"max_o'
            'verlap_ratio":0.4,"neighbor_skin":0.0005},"species_order":["small","large"],"time_st'
            'ep":3.2e-06},"packing_fraction":0.8,"physics_source":"PINNED","protocol":{"growth_re'
            'stitution":0.1,"growth_stages":60,"initial_packing_fraction":0.4,"kinetic_energy_per'
            '_grain":1e-14,"relax_chunk":1000,"relax_steps":60000,"steps_per_stage":400},"seed":0'
            "}"
        ),
        "hash": "16f9eea0b0828b32584242784b638a2f0b360680b82dde495f4d691ce0636bbd",
    },
    "small_0.76_s2_rule_bd": {
        "payload": (
            '{"algorithm_version":3,"config":{"basal_friction":{"grain":{"dynamic":0.4,"static":0'
            '.7},"gravity":9.81,"intruder":{"dynamic":0.7,"static":0.7},"rule":"coulomb","speed_t'
            'hreshold":0.0005,"spin_torque":false},"box":{"length_x":0.12,"length_y":0.08,"wall_m'
            'aterial":"glass"},"contacts":{"grain_grain":{"friction":1.2,"restitution":0.3},"grai'
            'n_intruder":{"friction":1.8,"restitution":0.7},"grain_wall":{"friction":0.4,"restitu'
            'tion":0.7},"intruder_wall":{"friction":0.4,"restitution":0.7}},"counts":{"large":181'
            ',"small":282},"grains":{"height":0.0032,"material":"polyurethane","species":{"large"'
            ':{"diameter":0.005},"small":{"diameter":0.004}}},"intruder":{"diameter":0.016,"heigh'
            't":0.0036,"material":"steel","start":[-0.04,0.0],"target_x":0.04},"materials":{"glas'
            's":{"density":2500.0,"poisson_ratio":0.23,"youngs_modulus":64000000000.0},"polyureth'
            'ane":{"density":1280.0,"poisson_ratio":0.5,"youngs_modulus":4140000.0},"steel":{"den'
            'sity":7800.0,"poisson_ratio":0.29,"youngs_modulus":1960000000.0}},"numerics":{"max_o'
            'verlap_ratio":0.4,"neighbor_skin":0.0005},"species_order":["small","large"],"time_st'
            'ep":3.2e-06},"packing_fraction":0.76,"physics_source":"PINNED","protocol":{"growth_r'
            'estitution":0.1,"growth_stages":60,"initial_packing_fraction":0.4,"kinetic_energy_pe'
            'r_grain":1e-14,"relax_chunk":1000,"relax_steps":60000,"steps_per_stage":400},"seed":'
            "2}"
        ),
        "hash": "d6e26e6e2e3bd644d72abae2822a68433caca13acba26556c426c432a51f266e",
    },
    "small_0.82_per_kind": {
        "payload": (
            '{"algorithm_version":3,"config":{"basal_friction":{"grain":{"dynamic":0.4,"static":0'
            '.7},"gravity":9.81,"intruder":{"dynamic":0.7,"static":0.7},"intruder_rule":"coulomb"'
            ',"rule":"stop","speed_threshold":0.0005,"spin_torque":false},"box":{"length_x":0.12,'
            '"length_y":0.08,"wall_material":"glass"},"contacts":{"grain_grain":{"friction":1.2,"'
            'restitution":0.3},"grain_intruder":{"friction":1.8,"restitution":0.7},"grain_wall":{'
            '"friction":0.4,"restitution":0.7},"intruder_wall":{"friction":0.4,"restitution":0.7}'
            '},"counts":{"large":195,"small":306},"grains":{"height":0.0032,"material":"polyureth'
            'ane","species":{"large":{"diameter":0.005},"small":{"diameter":0.004}}},"intruder":{'
            '"diameter":0.016,"height":0.0036,"material":"steel","start":[-0.04,0.0],"target_x":0'
            '.04},"materials":{"glass":{"density":2500.0,"poisson_ratio":0.23,"youngs_modulus":64'
            '000000000.0},"polyurethane":{"density":1280.0,"poisson_ratio":0.5,"youngs_modulus":4'
            '140000.0},"steel":{"density":7800.0,"poisson_ratio":0.29,"youngs_modulus":1960000000'
            '.0}},"numerics":{"max_overlap_ratio":0.4,"neighbor_skin":0.0005},"species_order":["s'
            'mall","large"],"time_step":3.2e-06},"packing_fraction":0.82,"physics_source":"PINNED'
            '","protocol":{"growth_restitution":0.1,"growth_stages":60,"initial_packing_fraction"'
            ':0.4,"kinetic_energy_per_grain":1e-14,"relax_chunk":1000,"relax_steps":60000,"steps_'
            'per_stage":400},"seed":1}'
        ),
        "hash": "b44704edf9580d7a18a206023b861962a10977a9e7a2bce89ad4274975b50156",
    },
    "small_same_kind_rule": {
        "payload": (
            '{"algorithm_version":3,"config":{"basal_friction":{"grain":{"dynamic":0.4,"static":0'
            '.7},"gravity":9.81,"intruder":{"dynamic":0.7,"static":0.7},"rule":"stop","speed_thre'
            'shold":0.0005,"spin_torque":false},"box":{"length_x":0.12,"length_y":0.08,"wall_mate'
            'rial":"glass"},"contacts":{"grain_grain":{"friction":1.2,"restitution":0.3},"grain_i'
            'ntruder":{"friction":1.8,"restitution":0.7},"grain_wall":{"friction":0.4,"restitutio'
            'n":0.7},"intruder_wall":{"friction":0.4,"restitution":0.7}},"counts":{"large":190,"s'
            'mall":298},"grains":{"height":0.0032,"material":"polyurethane","species":{"large":{"'
            'diameter":0.005},"small":{"diameter":0.004}}},"intruder":{"diameter":0.016,"height":'
            '0.0036,"material":"steel","start":[-0.04,0.0],"target_x":0.04},"materials":{"glass":'
            '{"density":2500.0,"poisson_ratio":0.23,"youngs_modulus":64000000000.0},"polyurethane'
            '":{"density":1280.0,"poisson_ratio":0.5,"youngs_modulus":4140000.0},"steel":{"densit'
            'y":7800.0,"poisson_ratio":0.29,"youngs_modulus":1960000000.0}},"numerics":{"max_over'
            'lap_ratio":0.4,"neighbor_skin":0.0005},"species_order":["small","large"],"time_step"'
            ':3.2e-06},"packing_fraction":0.8,"physics_source":"PINNED","protocol":{"growth_resti'
            'tution":0.1,"growth_stages":60,"initial_packing_fraction":0.4,"kinetic_energy_per_gr'
            'ain":1e-14,"relax_chunk":1000,"relax_steps":60000,"steps_per_stage":400},"seed":0}'
        ),
        "hash": "380fc7c5cf304c8c12aebd0832b7a093fde2b41ac7f0d253c12ca843b676283e",
    },
    "paper_0.806_dt": {
        "payload": (
            '{"algorithm_version":3,"config":{"basal_friction":{"grain":{"dynamic":0.4,"static":0'
            '.7},"gravity":9.81,"intruder":{"dynamic":0.7,"static":0.7},"rule":"coulomb","speed_t'
            'hreshold":0.0005,"spin_torque":false},"box":{"length_x":0.4,"length_y":0.4,"wall_mat'
            'erial":"glass"},"contacts":{"grain_grain":{"friction":1.2,"restitution":0.3},"grain_'
            'intruder":{"friction":1.8,"restitution":0.7},"grain_wall":{"friction":0.4,"restituti'
            'on":0.7},"intruder_wall":{"friction":0.4,"restitution":0.7}},"counts":{"large":3280,'
            '"small":5125},"grains":{"height":0.0032,"material":"polyurethane","species":{"large"'
            ':{"diameter":0.005},"small":{"diameter":0.004}}},"intruder":{"diameter":0.016,"heigh'
            't":0.0036,"material":"steel","start":[-0.16,0.0],"target_x":0.16},"materials":{"glas'
            's":{"density":2500.0,"poisson_ratio":0.23,"youngs_modulus":64000000000.0},"polyureth'
            'ane":{"density":1280.0,"poisson_ratio":0.5,"youngs_modulus":4140000.0},"steel":{"den'
            'sity":7800.0,"poisson_ratio":0.29,"youngs_modulus":1960000000.0}},"numerics":{"max_o'
            'verlap_ratio":0.4,"neighbor_skin":0.0005},"species_order":["small","large"],"time_st'
            'ep":1.6e-06},"packing_fraction":0.806,"physics_source":"PINNED","protocol":{"growth_'
            'restitution":0.1,"growth_stages":60,"initial_packing_fraction":0.4,"kinetic_energy_p'
            'er_grain":1e-14,"relax_chunk":1000,"relax_steps":60000,"steps_per_stage":400},"seed"'
            ":0}"
        ),
        "hash": "0d264ec69c60e331681396a576f39dfeb0ce1c4b4ed5a433052628d65f6d5477",
    },
}


def _pinned(payload: dict) -> dict:
    return {**payload, "physics_source": "PINNED"}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_run_identity_key_and_ids_do_not_move(name: str) -> None:
    spec = RunSpec(**SPECS[name])
    want = RUNS[name]
    assert to_json(spec.identity()) == want["identity"]
    assert spec.key == want["key"]
    assert spec.run_id == want["run_id"]
    assert spec.lineage_id == want["lineage_id"]


@pytest.mark.parametrize("name", sorted(SPECS))
def test_a_runs_packing_key_does_not_move(name: str) -> None:
    spec = RunSpec(**SPECS[name])
    cfg = spec.packing_config()
    payload = key_payload(cfg, spec.packing_fraction, spec.seed, spec.protocol())
    assert json_hash(_pinned(payload)) == RUNS[name]["packing_payload_hash"]
    path = cache_path(cfg, spec.packing_fraction, spec.seed, spec.protocol())
    assert path.name.rsplit("-", 1)[0] == RUNS[name]["cache_name"]


@pytest.mark.parametrize("name", sorted(CACHE))
def test_the_packing_cache_payload_does_not_move(name: str) -> None:
    preset, phi, seed, overrides = CACHE[name]
    cfg = load_config(preset, overrides)
    payload = _pinned(key_payload(cfg, resolve_packing_fraction(cfg, phi), seed, PackingProtocol()))
    assert to_json(payload) == PAYLOADS[name]["payload"]
    assert json_hash(payload) == PAYLOADS[name]["hash"]
