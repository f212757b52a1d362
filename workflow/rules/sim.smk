# The virtual robot: recordings in the formats a real robot writes (simulated sources only).

from lightning_pipe.sim.procedural import check_building_split, source_params

check_building_split(config)  # CLID's training stills never come from an eval building


rule simulate_sequence:
    output:
        fill(PATHS.capture_bag, seq=f"{{seq,{SIM_SEQ}}}"),
    params:
        scenario=lambda wc: seq_settings(wc.seq)["scenario"],
        seed=lambda wc: seq_settings(wc.seq).get("seed", config["seed"]),
        level=lambda wc: seq_settings(wc.seq)["capture_level"],
        stage=as_json_arg(lambda wc: sim_params(wc.seq)),
        code=code_version("sim"),
    log:
        "logs/sim/{seq}/capture.log",
    benchmark:
        "benchmarks/sim/{seq}/capture.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe simulate-sequence --scenario {params.scenario:q} --seed {params.seed:q} "
        "--level {params.level:q} --out {output:q} --params {params.stage:q} > {log:q} 2>&1"


use rule simulate_sequence as simulate_reference with:
    output:
        fill(PATHS.reference_bag, seq=f"{{seq,{SIM_SEQ}}}"),
    params:
        scenario=lambda wc: seq_settings(wc.seq)["scenario"],
        seed=lambda wc: seq_settings(wc.seq).get("seed", config["seed"]),
        level=lambda wc: int(wc.ref[3:]) / 100,
        stage=as_json_arg(lambda wc: sim_params(wc.seq)),
        code=code_version("sim"),
    log:
        "logs/sim/{seq}/{ref}.log",
    benchmark:
        "benchmarks/sim/{seq}/{ref}.tsv"


rule simulate_replay:
    input:
        schedule=PATHS.schedule,
    output:
        fill(PATHS.replay_bag, seq=f"{{seq,{SIM_SEQ}}}", sched="{sched,oracle|ilc}"),
    params:
        scenario=lambda wc: seq_settings(wc.seq)["scenario"],
        seed=lambda wc: seq_settings(wc.seq).get("seed", config["seed"]),
        stage=as_json_arg(lambda wc: sim_params(wc.seq)),
        code=code_version("sim", "formats"),
    log:
        "logs/sim/{seq}/replay_{sched}.log",
    benchmark:
        "benchmarks/sim/{seq}/replay_{sched}.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe simulate-sequence --scenario {params.scenario:q} --seed {params.seed:q} "
        "--schedule {input.schedule:q} --out {output:q} --params {params.stage:q} > {log:q} 2>&1"


rule simulate_static:
    output:
        directory(PATHS.static_sim),
    params:
        scenes=config["static"]["scenes"],
        width=config["static"]["width"],
        height=config["static"]["height"],
        seed=config["seed"],
        stage=as_json_arg(static_sim_params()),
        code=code_version("sim"),
    log:
        "logs/sim/static.log",
    benchmark:
        "benchmarks/sim/static.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe simulate-static --out {output:q} --count {params.scenes:q} "
        "--width {params.width:q} --height {params.height:q} --seed {params.seed:q} "
        "--params {params.stage:q} > {log:q} 2>&1"


rule simulate_mit:
    output:
        directory(PATHS.mit_sim),
    params:
        scenes=config["mit"]["scenes"],
        mip=config["mit"]["mip"],
        seed=config["seed"] + 1,
        stage=as_json_arg(source_params(config["mit"])),
        code=code_version("sim"),
    log:
        "logs/sim/mit.log",
    benchmark:
        "benchmarks/sim/mit.tsv"
    threads: 1
    conda:
        CONDA_ENV
    shell:
        "lightning-pipe simulate-mit --out {output:q} --count {params.scenes:q} "
        "--mip {params.mip:q} --seed {params.seed:q} --params {params.stage:q} > {log:q} 2>&1"
