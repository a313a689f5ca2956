"""The mission service: a REST API (FastAPI) in front of the bus, and the system's memory.

Missions, their numbered events, summaries, collision verdicts and artifact locations live in a
database (SQLite by default, PostgreSQL with FLYALONG_DATABASE_URL); the bus drives their status
(services.api.follower). `flyalong service api` runs it; docs/api.md describes it.
"""
