# `kubectl apply -k deploy/kubernetes` applies the service; the dataset Jobs are applied on their own when wanted.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - models-pvc.yaml
  - deployment.yaml
  - service.yaml
