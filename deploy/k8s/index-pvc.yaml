# The living index (docs/repository.md): one folder on a ReadWriteMany volume (NFS, CephFS, EFS,
# Filestore, ...) that the writer writes and every coordinator and shard replica reads. It is the
# one source of truth: each commit is a new generation in it, and the shards refresh to it.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: motionsearch-index
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: index
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 10Gi
