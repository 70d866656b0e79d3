#!/usr/bin/env bash
# Mutation testing of the learning code with cargo-mutants (crates.io).
#
# Each group mutates the functions that decide what an algorithm learns (its
# update, targets, losses, exploration and schedules; an env's step, reward and
# termination) and runs only the tests of that area. The groups leave out
# logging, config validation, rendering, benchmarks and the hand-tuned speed
# kernels (nets::fused, whose tests compare them bit for bit with a plain
# reference); the whole pass is sized to about an hour on 2 cores. Not part of
# `make test`.
#
#   make mutants                       every group, one after the other
#   make mutants GROUP="a2c mpc"       some of them
#   tests/mutants.sh --list            the groups and their mutant counts (no build)
#
# Output: target/mutants-out/GROUP/mutants.out/ (caught.txt, missed.txt,
# timeout.txt, unviable.txt, outcomes.json) and one summary line per group.
# Mutants are made in place (each file is restored after its mutant, and on
# Ctrl-C: do not edit the tree meanwhile) and built with the `mutants` profile
# (dependencies optimised, hammerlab unoptimised and incremental), so a mutant
# rebuilds in ~8 s; the first group
# compiles the dependencies for that profile once (~5 min on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."

die() { echo "mutants: $*" >&2; exit 1; }

ALL="a2c dqn her ppo mpc ac gae replay her_buffer gridworlds nets"

# group NAME -> FILES (array), RE (regex over mutant names), TESTS (test-name filters)
group() {
  case "$1" in
    a2c) FILES=(src/algos/a2c.rs src/envs/cartpole.rs)
      RE='Agent::update|test_episode|softmax|a2c\.rs:[0-9:]+: .* in run$|CartPole::step|is_terminal'
      TESTS=(a2c:: cartpole::) ;;
    dqn) FILES=(src/algos/dqn.rs)
      RE='td_target|Agent::update|sync_target|epsilon|Agent::act|Agent::greedy|argmax_ties|huber|Replay::sample|Replay::push_step'
      TESTS=(dqn:: gridworlds::) ;;
    gridworlds) FILES=(src/envs/gridworlds.rs)
      RE='AppleWorld::step|AppleWorld::potential|MinesWorld::step|MinesWorld::potential|moved|manhattan|mine_count_range'
      TESTS=(gridworlds::) ;;
    her) FILES=(src/algos/ddpg_her.rs src/algos/ddpg_her/io.rs src/nets/ddpg.rs)
      RE='Agent::update_on|Agent::td_target|Agent::update_targets|explore|evaluate|Job::cycle|q_regression|q_ascent|CriticGrads::step'
      TESTS=(her_update:: her::) ;;
    her_buffer) FILES=(src/buffers/her.rs)
      RE='HerBuffer::sample|HerConfig::relabel_p|HerBuffer::ag_at'
      TESTS=(her_update:: her:: buffers::) ;;
    ppo) FILES=(src/algos/ppo.rs src/nets/optim.rs)
      RE='fill|collect|Agent::minibatch_loss|reverse_kl|Agent::update|Agent::epoch_step|iteration|GradSum::'
      TESTS=(agents:: vec_env::ppo algos:: learning::) ;;
    gae) FILES=(src/buffers/rollout.rs)
      RE='compute_gae|normalize_advantages|ppo_clip_loss'
      TESTS=(buffers:: agents:: learning::) ;;
    ac) FILES=(src/algos/ac.rs src/nets/ensemble.rs)
      RE='Agent::td_target|Agent::update_critic|Agent::update_actor|action_grad|q_ascent|Members::|in learn$'
      TESTS=(agents:: algos:: learning::) ;;
    replay) FILES=(src/buffers/replay.rs)
      RE='ReplayBuffer::nstep|ReplayBuffer::sample|ReplayBuffer::window'
      TESTS=(buffers::) ;;
    mpc) FILES=(src/mpc/planner.rs)
      RE='.'
      TESTS=(mpc::) ;;
    nets) FILES=(src/nets/optim.rs src/nets/dist.rs)
      RE='adam_elem|clip_grad_norm|grad_norm|TruncatedNormal::|straight_through|kl_normal'
      TESTS=(dist:: agents::adam agents::clip_grad_norm fused::) ;;
    *) die "unknown group '$1' (groups: $ALL)" ;;
  esac
}

args() { # the cargo-mutants arguments of the current group
  local a=()
  for f in "${FILES[@]}"; do a+=(--file "$f"); done
  a+=(--re "$RE")
  printf '%s\n' "${a[@]}"
}

command -v cargo-mutants >/dev/null 2>&1 || die "cargo-mutants is not installed: cargo install --locked cargo-mutants"

if [ "${1:-}" = "--list" ]; then
  total=0
  for g in $ALL; do
    group "$g"; mapfile -t A < <(args)
    n=$(cargo mutants --list "${A[@]}" 2>/dev/null | wc -l)
    total=$((total + n)); printf '%-11s %4d mutants  %s\n' "$g" "$n" "${FILES[*]}"
  done
  printf '%-11s %4d\n' all "$total"; exit 0
fi

groups=${*:-$ALL}
summary=()
for g in $groups; do
  group "$g"; mapfile -t A < <(args)
  out="target/mutants-out/$g"; mkdir -p "$out"
  echo "mutants: group $g (${FILES[*]})"
  # Exit status 2 means "some mutants were missed": the counts say it, keep going.
  status=0
  cargo mutants "${A[@]}" --in-place --profile mutants --baseline skip --timeout "${MUTANTS_TIMEOUT:-120}" --output "$out" \
    -- --test it -- "${TESTS[@]}" || status=$?
  [ "$status" -le 3 ] || die "cargo-mutants failed on group $g (exit $status)"
  counts=""
  for k in caught missed timeout unviable; do
    f="$out/mutants.out/$k.txt"; counts+="$k $( [ -f "$f" ] && wc -l <"$f" || echo 0), "
  done
  summary+=("$g: ${counts%, }")
done
printf 'mutants: %s\n' "${summary[@]}"
