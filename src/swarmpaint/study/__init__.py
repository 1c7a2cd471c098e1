"""User studies (paper IV, issue 11): study files, trials and scoring, the SQLite store.

A study file (:mod:`swarmpaint.study.studyfile`) names the conditions, tasks and their order;
:mod:`swarmpaint.study.trials` runs its trials over a real operator session and scores them
(:mod:`swarmpaint.study.scoring`); :mod:`swarmpaint.study.db` keeps every finished trial and
every answer in one SQLite database per study.
"""
