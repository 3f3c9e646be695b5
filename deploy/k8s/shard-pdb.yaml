# At most one shard pod down at a time for voluntary disruptions (node drains, upgrades): with
# 2 or more replicas per shard, every shard keeps a serving replica. (A per-shard budget is not
# possible: which shard a pod serves is its ordinal mod S, not a label.)
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: motionsearch-shard
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: shard
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: motionsearch
      app.kubernetes.io/component: shard
