base: /tmp/rk/base.yaml
pruning:
  views:
    method: vcvp
    keyframes: 10
    virtual_views: C
