"""The experimenter service: the session engine with people, over HTTP (FastAPI, uvicorn).

`masc serve [--data DIR] [--host 127.0.0.1] [--port 8000] [--profile all-in-one]` starts it:
an app factory (`main.create_app`), one router per resource (studies, participants, sessions,
trials, surveys, exports, live), dependencies for the settings, the store and the bus that tests
override (`deps.py`), and a lifespan that owns the one Zenoh session and the deployment's
supervisor process.
"""
