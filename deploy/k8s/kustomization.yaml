# motion-search on Kubernetes: `kubectl apply -k deploy/k8s` (or `kubectl kustomize deploy/k8s`).
#
# 4 shards x 2 replicas = 8 shard pods in one StatefulSet (pod k serves shard k mod 4), behind a
# headless Service; 2 read-only coordinators behind a ClusterIP Service; one writer coordinator
# (--writer, AddMotions and RemoveMotions) behind its own Service; all on one ReadWriteMany volume
# holding the living index, read-write for the writer only. docs/deploy.md explains the layout.
#
# To change the layout, keep three things in step (docs/deploy.md, "Scaling"):
#   - the index:      motionsearch index --shards S   (the image's demo index has S = 4)
#   - topology.txt:   bash deploy/k8s/gen-topology.sh S R > deploy/k8s/topology.txt
#   - replicas below: S x R
# The initContainers (index-sync.sh) refuse to start a pod when these disagree.
#
# TLS is on by default (docs/security.md): first create the Secrets the pods mount,
#   bash deploy/k8s/create-secrets.sh [--namespace NS]
# (certificates from deploy/gen-certs.sh, or your own CA's; a token file).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

resources:
  - index-pvc.yaml
  - shard-service.yaml
  - shard-statefulset.yaml
  - shard-pdb.yaml
  - coordinator-deployment.yaml
  - coordinator-service.yaml
  - coordinator-pdb.yaml
  - writer-deployment.yaml
  - writer-service.yaml
  - network-policy.yaml

# The shard pods: shards x replicas per shard.
replicas:
  - name: motionsearch-shard
    count: 8

# One image for every container; build it with deploy/Dockerfile (docs/deploy.md).
# Point at your registry with: kustomize edit set image motionsearch=REGISTRY/motionsearch:TAG
images:
  - name: motionsearch
    newTag: latest

configMapGenerator:
  # The coordinator's --topology file: one line per shard, "S ADDR [ADDR ...]". Generated with a
  # content hash in its name, so an edit rolls the coordinators onto the new topology.
  - name: motionsearch-topology
    files:
      - topology.txt
  # Seeds the shared index volume (the writer's initContainer) or waits for it (the others'),
  # after checking the pod against topology.txt.
  - name: motionsearch-index-sync
    files:
      - index-sync.sh
