# Sourced by the session's scripts: start_server PORT LOG [hamlet serve flags…] starts the
# release binary on 127.0.0.1:PORT (metrics on PORT+1000), waits until it answers, and stops
# it when the calling script exits; fails at once if the server exits (e.g. refused a flag).
start_server() {
  local port=$1 log=$2
  shift 2
  target/release/hamlet serve --listen 127.0.0.1:$port --metrics-listen 127.0.0.1:$((port + 1000)) --threads 1 "$@" > "$log" 2>&1 &
  SERVER=$!
  trap 'kill $SERVER 2>/dev/null' EXIT
  for _ in $(seq 60); do
    # a server that refused its flags is gone at once: say why instead of waiting a minute
    kill -0 $SERVER 2>/dev/null || { echo "hamlet serve on port $port exited: $(tail -n 2 "$log")" >&2; return 1; }
    python -c "import grpc; grpc.channel_ready_future(grpc.insecure_channel('127.0.0.1:$port')).result(timeout=1)" 2>/dev/null && return 0
    sleep 1
  done
  echo "hamlet serve on port $port did not come up; see $log" >&2
  return 1
}
