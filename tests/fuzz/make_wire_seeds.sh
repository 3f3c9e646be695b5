#!/usr/bin/env bash
# Writes the seed corpus of wire_fuzz (tests/fuzz/corpus/wire/): real
# serialized messages, each prefixed with the byte wire_fuzz.cc reads as the
# message kind, encoded from text format by protoc.
#
#   tests/fuzz/make_wire_seeds.sh
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
out="$root/tests/fuzz/corpus/wire"
mkdir -p "$out"
proto="motionsearch/v1/motionsearch.proto"

# seed NAME KIND MESSAGE TEXT
seed() {
  { printf "\\x$(printf %02x "$2")"; printf '%s' "$4" | protoc -I "$root/proto" --encode="motionsearch.v1.$3" "$proto"; } >"$out/$1"
}
lists18() {
  local s=""
  for n in $(seq 1 18); do s+="lists { entries { pattern: $n begin: 0 end: 10 } entries { pattern: 2 begin: 10 end: 25 } } "; done
  printf '%s' "$s"
}
weights18() {
  local s=""
  for n in $(seq 1 18); do s+="weights: 1 "; done
  printf '%s' "$s"
}
bvh='HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 2\nFrame Time: 0.0083333\n0 0 0\n1 2 3\n'

seed shard_search 0 ShardSearchRequest "library_id: \"abc\" query { $(lists18) features { fps: 30 dims: 2 codes: \"\\001\\002\\003\\004\" } feature_frames { begin: 0 end: 2 } } top_n: 10 $(weights18) max_tolerance: 0.3 min_con_num: 2 alpha: 0.5 mode: MATCH_MODE_SUBSEQUENCE exclude_ids: \"walk_01\" exclude_regions { motion_id: \"run_02\" frames { begin: 5 end: 40 } } refine: true"
seed search_file 1 SearchRequest "query { file { name: \"q.bvh\" content: \"$bvh\" } frames { begin: 0 end: 2 } } top_n: 5 weights { key: \"upper_body\" value: 2 } match { mode: MATCH_MODE_WHOLE }"
seed search_hybrid 1 SearchRequest "parts { node: \"upper_body\" source { motion_id: \"punch_01\" } } parts { node: \"lower_body\" source { file { name: \"w.bvh\" content: \"$bvh\" } } } preset: \"arms\" exclude_ids: \"x\" include_self: true"
seed search_amc 1 SearchRequest "query { file { name: \"t_01.amc\" content: \":FULLY-SPECIFIED\\n1\\nroot 0 0 0 0 0 0\\n\" asf_content: \":bonedata\\n begin\\n name a\\n end\\n\" } }"
seed motion 2 Motion "info { id: \"walk_01\" source_path: \"takes/walk_01.bvh\" fps: 120 num_frames: 40 shard: 1 } $(lists18) features { fps: 30 dims: 3 codes: \"\\001\\002\\003\\004\\005\\006\" }"
seed hit 3 SearchHit "motion_id: \"walk_02\" source_path: \"takes/walk_02.bvh\" score: 0.75 frames { begin: 3 end: 90 } $(for n in $(seq 1 18); do printf 'node_scores: 0.5 '; done) shard: 2 query_frames { begin: 0 end: 80 } frame_similarity: 0.9"
seed match 4 MatchParams "max_tolerance: 0.25 min_con_num: 3 alpha: 0.4 mode: MATCH_MODE_SUBSEQUENCE salience: true"
seed export 6 ExportMotionRequest "motion_id: \"16_15\" frames { begin: 10 end: 200 } mirror: true"
printf '\x05%s' "parts[0].node: unknown body node 'caf$(printf '\xc3\xa9')'$(printf '\x01\xff')" >"$out/error_text"
ls -la "$out" >&2
