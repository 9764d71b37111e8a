"""Studies: what is measured with the twin and the policies, above both (sim, msarnn) and naming no model.

    scenario.py, scenario_file.py, sampling.py   scenario files: the schema, reading (extends), episode draws
    sweep_file.py      sweep files (scenarios × policies)
    policies.py        the policy registry: expert, MSARNN, and any baseline, by kind (the runner names none)
    jobs.py            the resumable job loop (process pool or Ray) that sweeps and collection share
    rollout.py         one scenario episode × one policy → one record (and a video, a trace)
    sweep.py, collect.py, dagger.py              sweeps; expert demonstrations; one DAgger round
    report.py, analysis.py, video.py, look.py    Wilson intervals and charts; PCA of traces; videos; "does it look"
    envs.py            the four tasks as Gymnasium environments
    twin_server.py, remote_eval.py               the twin behind the ZeroMQ link, and evaluation through it
    ray_backend.py, runfolder.py                 Ray tasks for the job loop; what a run folder holds
"""
