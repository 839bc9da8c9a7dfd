"""gustcli.ident"""
