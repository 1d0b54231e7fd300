# One image for every service; the compose file picks the subcommand.
FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 RERUN_ANALYTICS=0 PIP_NO_CACHE_DIR=1
WORKDIR /opt/blimp
COPY pyproject.toml README.md ./
COPY schemas ./schemas
COPY services ./services
COPY dashboards ./dashboards
COPY deploy ./deploy
RUN pip install . && useradd --system --create-home blimp
USER blimp
RUN rerun analytics disable >/dev/null 2>&1 || true
ENTRYPOINT ["blimp"]
CMD ["--help"]
