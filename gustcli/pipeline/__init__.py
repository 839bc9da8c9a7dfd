"""gustcli.pipeline"""
