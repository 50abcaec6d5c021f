# exogait: the API and the live view in one image (docs/deployment.md).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

RUN useradd --create-home --uid 10001 exogait
WORKDIR /app

# constraints.txt pins every runtime dependency: a rebuild installs the same mujoco and numpy,
# so the science's stamp stays the same (interrupted jobs resume, cached landscapes are reused).
COPY pyproject.toml README.md constraints.txt ./
# The layers, imported as exogait.<folder> (docs/architecture.md).
COPY models ./models
COPY sessions ./sessions
COPY web ./web
COPY server ./server
RUN pip install --no-cache-dir -c constraints.txt .

USER 10001
WORKDIR /home/exogait
# The database's directory: an explicitly configured SQLite path must exist (exogait creates
# only the directory of its built-in default). A volume, so that the database (and the server
# lock file beside it) outlives the container; a bind mount must be writable by uid 10001.
RUN mkdir /home/exogait/data
VOLUME /home/exogait/data
# 8000: the REST API and the live view at /live/ (viser itself listens on loopback only).
EXPOSE 8000
ENV EXOGAIT_DATABASE_URL=sqlite:////home/exogait/data/exogait.sqlite3
# Readiness: /ready answers 200 while the database answers, 503 when not. The slim image has no
# curl: python's urlopen raises (exit code 1) on an error status, a refused connection or a timeout.
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import urllib.request as r; r.urlopen('http://127.0.0.1:8000/ready', timeout=4)"]
CMD ["exogait", "serve", "--host", "0.0.0.0", "--port", "8000"]
