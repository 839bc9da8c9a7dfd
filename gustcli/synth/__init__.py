"""gustcli.synth"""
