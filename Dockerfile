# exogait: the API and the live view in one image.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

RUN useradd --create-home --uid 10001 exogait
WORKDIR /app

COPY pyproject.toml README.md ./
COPY exogait ./exogait
RUN pip install --no-cache-dir .

USER 10001
WORKDIR /home/exogait
# The database's directory: an explicitly configured SQLite path must exist (exogait creates
# only the directory of its built-in default).
RUN mkdir /home/exogait/data
# 8000: the REST API and the live view at /live/ (viser itself listens on loopback only).
EXPOSE 8000
ENV EXOGAIT_DATABASE_URL=sqlite:////home/exogait/data/exogait.sqlite3
CMD ["exogait", "serve", "--host", "0.0.0.0", "--port", "8000"]
