#!/usr/bin/env bash
# Install (if needed) and start a PostgreSQL server on 127.0.0.1:5432 with a database `sb3c`
# owned by user `sb3c` (password `sb3c`). The sweep tests read SB3C_POSTGRES_URL or use this one.
set -euo pipefail
if ! ls /usr/lib/postgresql/*/bin/postgres >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq postgresql >/dev/null
fi
ver=$(ls /usr/lib/postgresql | sort -n | tail -n 1)
if ! pg_lsclusters -h 2>/dev/null | grep -q "^$ver main"; then
  pg_createcluster "$ver" main >/dev/null
fi
pg_ctlcluster "$ver" main start 2>/dev/null || true
for _ in $(seq 1 30); do
  pg_isready -h 127.0.0.1 -p 5432 -q && break
  sleep 1
done
su postgres -c "psql -tAc \"SELECT 1 FROM pg_roles WHERE rolname='sb3c'\"" | grep -q 1 \
  || su postgres -c "psql -qc \"CREATE USER sb3c WITH PASSWORD 'sb3c'\""
su postgres -c "psql -tAc \"SELECT 1 FROM pg_database WHERE datname='sb3c'\"" | grep -q 1 \
  || su postgres -c "psql -qc \"CREATE DATABASE sb3c OWNER sb3c\""
echo "ci: PostgreSQL $ver ready at postgresql://sb3c:sb3c@127.0.0.1:5432/sb3c"
