class Run: pass
def run(*a, **k): raise NotImplementedError
