"""Studies: what is measured with the twin and the policies, above both (sim, msarnn) and naming neither model.

    scenario.py, sampling.py, sweep_file.py   the TOML study files (typed, validated) and their episode draws
    policies.py        the policy registry: expert, MSARNN, and any baseline, by kind (the runner names none)
    jobs.py            the resumable job loop (process pool or Ray) that sweeps and collection share
    rollout.py, sweep.py, collect.py          one episode → one record; scenario × policy × seed; demonstrations
    report.py, analysis.py, video.py, look.py Wilson intervals and charts; PCA of traces; videos; "does it look"
    envs.py            the four tasks as Gymnasium environments
    twin_server.py, remote_eval.py            the twin behind the ZeroMQ link, and evaluation through it
"""
